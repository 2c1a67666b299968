/// <reference types="webxr" />
import type * as THREE from 'three';
import { XrTracking } from '../src/index.js';
import type { TrackerPose } from './targets.js';

/** Where a hand's pose came from: a hand-tracking wrist joint is preferred over a controller grip. */
export type HandSource = 'wrist' | 'grip';
export type HandFeed = { tracked: true; pose: TrackerPose; source: HandSource } | { tracked: false };

export interface XrFeed {
  head: TrackerPose;
  leftHand: HandFeed;
  rightHand: HandFeed;
}

export type XrMode = 'immersive-vr' | 'immersive-ar';

export interface XrHandlers {
  started(mode: XrMode): void;
  ended(): void;
  /** Either controller squeezed: the user asks for a height calibration. */
  squeeze(): void;
}

export interface XrSession {
  readonly presenting: boolean;
  readonly mode: XrMode | null;
  /** Supported modes, known once the capability checks resolved. */
  readonly supported: Readonly<Record<XrMode, boolean>>;
  /** Reads the viewer and hand poses of this XR frame in the local-floor space; null outside a session. */
  read(frame: XRFrame | undefined): XrFeed | null;
  /** The wearer's standing height (m), which scales the viewer-to-head offset (after a calibration). */
  setHeight(height: number): void;
  start(mode: XrMode): Promise<void>;
  end(): Promise<void>;
}

export interface XrButtons {
  vr: HTMLButtonElement;
  ar: HTMLButtonElement;
  note: HTMLElement;
}

/**
 * Shows Enter VR / Enter AR where `navigator.xr.isSessionSupported` says yes and runs the session through
 * three.js's WebXRManager in a local-floor space, so XR poses share the desktop scene's frame (floor at y=0).
 */
export async function setupXR(renderer: THREE.WebGLRenderer, buttons: XrButtons, handlers: XrHandlers): Promise<XrSession> {
  const supported: Record<XrMode, boolean> = { 'immersive-vr': false, 'immersive-ar': false };
  const xr = navigator.xr;
  if (xr) {
    const check = async (mode: XrMode): Promise<boolean> => {
      try {
        return await xr.isSessionSupported(mode);
      } catch {
        return false; // blocked by permissions policy or an insecure origin
      }
    };
    [supported['immersive-vr'], supported['immersive-ar']] = await Promise.all([check('immersive-vr'), check('immersive-ar')]);
  }
  buttons.vr.hidden = !supported['immersive-vr'];
  buttons.ar.hidden = !supported['immersive-ar'];
  if (!xr) buttons.note.textContent = 'WebXR not available';
  else if (!supported['immersive-vr'] && !supported['immersive-ar']) buttons.note.textContent = 'no XR device found';

  let session: XRSession | null = null;
  let mode: XrMode | null = null;
  // The head joint from the viewer (the default viewer offset), hand poses with the device offset of each
  // input profile applied (the library's table).
  const tracking = new XrTracking();

  const onEnd = (): void => {
    session = null;
    mode = null;
    handlers.ended();
  };

  const start = async (m: XrMode): Promise<void> => {
    if (!xr || session) return;
    const s = await xr.requestSession(m, {
      requiredFeatures: ['local-floor'],
      optionalFeatures: ['hand-tracking'],
    });
    session = s;
    mode = m;
    s.addEventListener('end', onEnd, { once: true });
    s.addEventListener('squeezestart', () => handlers.squeeze());
    renderer.xr.setReferenceSpaceType('local-floor');
    await renderer.xr.setSession(s);
    handlers.started(m);
  };

  buttons.vr.addEventListener('click', () => void start('immersive-vr').catch(report));
  buttons.ar.addEventListener('click', () => void start('immersive-ar').catch(report));
  function report(e: unknown): void {
    buttons.note.textContent = `XR failed: ${e instanceof Error ? e.message : String(e)}`;
  }

  return {
    get presenting() {
      return session !== null;
    },
    get mode() {
      return mode;
    },
    supported,
    setHeight(height) {
      tracking.setHeight(height);
    },
    read(frame) {
      const ref = renderer.xr.getReferenceSpace();
      if (!frame || !session || !ref) return null;
      const read = tracking.read(frame, ref, session.inputSources);
      if (!read) return null;
      const hand = (side: 'left' | 'right'): HandFeed => {
        const pose = side === 'left' ? read.input.leftHand : read.input.rightHand;
        const source = read.sources[side];
        return pose && source ? { tracked: true, pose, source: source.space } : { tracked: false };
      };
      return { head: read.input.head, leftHand: hand('left'), rightHand: hand('right') };
    },
    start,
    async end() {
      await session?.end();
    },
  };
}
