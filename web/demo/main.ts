// The demo page: a body driven by three tracker gizmos (desktop) or by a WebXR headset and hands.
// This file only wires the pieces together; each concept lives in its own module.
import * as THREE from 'three';
import { type BodyPose, createBackend, type DemoBackend, modelFromQuery, type SolveInput, type SolveOutput } from './backend.js';
import { type BodyView, createBodyView } from './body-view.js';
import { type Characters, createCharacters } from './character.js';
import { createFootprints } from './footprints.js';
import { createMeshGhosts, createSkeletonGhosts, type MeshGhosts, type SkeletonGhosts } from './ghosts.js';
import { createGizmos } from './gizmos.js';
import { type DemoSnapshot, type FlagDemoApi, screenProbe } from './hooks.js';
import { createHud } from './hud.js';
import { createMirror } from './mirror.js';
import { createPanel, type PresetName } from './panel.js';
import { presetPoses } from './presets.js';
import { type DemoSettings, defaultSettings, MAX_SAMPLES } from './settings.js';
import { createStage } from './scene.js';
import { createTargets, TRACKERS, type TrackerName, type TrackerPose } from './targets.js';
import { rampCss, SPREAD_FULL_SCALE_M, spreadColors, vertexSpread } from './uncertainty.js';
import { type HandSource, setupXR, type XrFeed, type XrMode, type XrSession } from './xr.js';

const MODEL_BASE_URL = '/models/';
const MAX_MESH_GHOSTS = 8;
// Longer than the library's release blend (0.15 s).
const BLEND_RESOLVE_MS = 1000;

const byId = <T extends HTMLElement>(id: string): T => {
  const el = document.getElementById(id);
  if (!el) throw new Error(`demo markup is missing #${id}`);
  return el as T;
};

async function main(): Promise<void> {
  const params = new URLSearchParams(location.search);
  // The emulator must be installed before the renderer: three.js reads the XR globals when it is built.
  const emulator = params.has('iwer') ? (await import('./iwer.js')).installEmulatedHeadset() : null;

  const stage = createStage(byId('app'));
  const { renderer, scene, camera, orbit } = stage;
  const hud = createHud(byId('hud'));
  const settings: DemoSettings = defaultSettings();
  const targets = createTargets();
  scene.add(targets.group);

  // Solve bookkeeping: each input change bumps `inputVersion`; a solve records the version it read, so
  // `settled()` knows when the body on screen matches the gizmos. One solve in flight at a time keeps the
  // worker busy at display rate without a backlog.
  let inputVersion = 1;
  let solvedVersion = 0;
  let inFlight = false;
  let solveCount = 0;
  let lastSolve: SolveOutput | null = null;
  let shown: BodyPose | null = null;
  let solvedInput: SolveInput | null = null;
  let lastError: string | null = null;
  let renderedVersion = 0;
  // Desktop frames are drawn on demand (camera, gizmo, solve or setting changed): an idle page then
  // costs nothing, which matters on laptops and for software-rendered test browsers.
  let needsRender = true;
  const invalidate = (): void => {
    needsRender = true;
  };
  orbit.addEventListener('change', invalidate);
  window.addEventListener('resize', invalidate);
  // When the input or a setting last changed: a released foot's blend is finished by solving again for a
  // moment after it (the desktop solves only on change), not forever.
  let changedAt = 0;
  const changed = (): void => {
    inputVersion++;
    changedAt = performance.now();
    invalidate();
  };

  const gizmos = createGizmos(scene, camera, renderer.domElement, orbit, targets, () => changed());
  gizmos.setMode(settings.gizmoMode);
  for (const t of TRACKERS) gizmos.controls[t].addEventListener('change', invalidate);

  hud.status('loading models…');
  let backend: DemoBackend;
  try {
    const model = modelFromQuery(params);
    if (model === null) throw new Error(`?model=${params.get('model')}: expected default, commercial or temporal`);
    backend = await createBackend(MODEL_BASE_URL, model);
  } catch (e) {
    const message = e instanceof Error ? e.message : String(e);
    hud.status(`failed to load: ${message}`);
    throw e;
  }
  const body = backend.body;
  hud.status(backend.usesWorker ? 'worker inference' : 'main-thread inference');

  // Betas of the height slider's height, its other sliders as betas[1..].
  const betasFor = (): Float32Array => body.height?.betas(settings.height, settings.shape) ?? new Float32Array(10);
  let betas = betasFor();
  const range = body.height?.range ?? null;

  const view: BodyView = createBodyView(body);
  scene.add(view.mesh, view.firstPerson);
  const mirror = createMirror();
  mirror.group.add(view.mirrorMesh);
  scene.add(mirror.group, mirror.frame);
  const skeletonGhosts: SkeletonGhosts = createSkeletonGhosts(body.parents, MAX_SAMPLES);
  const meshGhosts: MeshGhosts = createMeshGhosts(view.indexAttribute, body.vertexCount, MAX_MESH_GHOSTS);
  scene.add(skeletonGhosts.object, meshGhosts.group);
  const footprints = createFootprints();
  scene.add(footprints.group);
  let bodyVisible = true;
  let xrSession: XrSession | null = null;
  let ghostCount = 0;
  let coloured = false;
  const spread = new Float32Array(body.vertexCount);
  const colors = new Float32Array(body.vertexCount * 3);

  const legend = document.createElement('div');
  legend.id = 'legend';
  legend.hidden = true;
  legend.innerHTML = `<span>0</span><i style="background:${rampCss()}"></i><span>≥ ${(SPREAD_FULL_SCALE_M * 100).toFixed(0)} cm</span>`;
  document.body.append(legend);

  // A loaded character takes the built-in body's place (the ghosts stay).
  let characters: Characters | null = null;
  const applyVisibility = (): void => {
    const presenting = xrSession?.presenting ?? false;
    const own = bodyVisible && !characters?.active;
    view.mesh.visible = own && !presenting;
    view.firstPerson.visible = own && presenting;
    mirror.group.visible = own && presenting && settings.mirror;
    mirror.frame.visible = presenting && settings.mirror;
    skeletonGhosts.object.visible = bodyVisible && settings.ghosts === 'skeleton';
    meshGhosts.group.visible = bodyVisible && settings.ghosts === 'mesh';
    legend.hidden = !settings.uncertainty;
    invalidate();
  };

  const sampleCount = (): number => {
    if (settings.uncertainty || settings.ghosts !== 'none') return settings.samples;
    return settings.latent === 'sample' ? 1 : 0;
  };

  const currentInput = (): SolveInput => ({
    head: targets.pose('head'),
    leftHand: settings.leftTracked ? targets.pose('leftHand') : { tracked: false },
    rightHand: settings.rightTracked ? targets.pose('rightHand') : { tracked: false },
  });

  const showSolve = (out: SolveOutput, input: SolveInput): void => {
    shown = out;
    characters?.show(shown, out.betas, input);
    if (characters?.playing) return; // the take being played back owns the view
    body.skin(out.betas, shown, view.positions, view.normals);
    view.commit();
    footprints.update(out.feet);
    coloured = settings.uncertainty && out.uncertainty !== null;
    if (coloured && out.uncertainty) {
      vertexSpread(body.weights, body.jointCount, out.uncertainty, spread);
      view.setColors(spreadColors(spread, colors));
    } else {
      view.setColors(null);
    }
    ghostCount = 0;
    if (settings.ghosts === 'skeleton') {
      skeletonGhosts.update(out.samples.map((s) => s.joints));
      ghostCount = out.samples.length;
    } else {
      skeletonGhosts.clear();
    }
    if (settings.ghosts === 'mesh') {
      const n = Math.min(out.samples.length, MAX_MESH_GHOSTS);
      for (let i = 0; i < n; i++) body.skin(out.betas, out.samples[i] as BodyPose, meshGhosts.buffers[i], meshGhosts.normalBuffers[i]);
      meshGhosts.commit(n);
      ghostCount = n;
    } else {
      meshGhosts.clear();
    }
    invalidate();
  };

  const pump = (): void => {
    if (inFlight || solvedVersion === inputVersion) return;
    const version = inputVersion;
    const input = currentInput();
    const started = performance.now();
    inFlight = true;
    backend
      // In a headset the body is smoothed over time; on the desktop it follows the gizmos exactly. Both
      // plant the feet: dragging the head bends the legs over feet that stay on the floor.
      .solve(input, { latent: settings.latent, samples: sampleCount(), betas, ik: settings.ik, smooth: xrSession?.presenting ?? false, plantFeet: settings.plantFeet })
      .then((out) => {
        if (!out) return;
        if (out.blending && performance.now() - changedAt < BLEND_RESOLVE_MS) {
          inputVersion++;
          invalidate();
        }
        hud.solved(performance.now() - started, out.computeMs);
        lastSolve = out;
        solvedInput = input;
        solveCount++;
        showSolve(out, input);
        lastError = null;
      })
      .catch((e: unknown) => {
        // A bad frame (e.g. a NaN pose from a device) is reported and skipped; the next change retries.
        lastError = e instanceof Error ? e.message : String(e);
        hud.status(`solve failed: ${lastError}`);
      })
      .finally(() => {
        solvedVersion = version;
        inFlight = false;
      });
  };

  const applyPreset = (name: PresetName): void => {
    const poses = presetPoses(name, body.restJoints(betas));
    for (const t of TRACKERS) targets.set(t, poses[t]);
    changed();
  };

  const onSetting = (key: keyof DemoSettings): void => {
    switch (key) {
      case 'gizmoMode':
        gizmos.setMode(settings.gizmoMode);
        return;
      case 'leftTracked':
      case 'rightTracked':
        targets.setTracked('leftHand', settings.leftTracked);
        targets.setTracked('rightHand', settings.rightTracked);
        gizmos.setEnabled('leftHand', settings.leftTracked);
        gizmos.setEnabled('rightHand', settings.rightTracked);
        break;
      case 'height':
      case 'shape':
        betas = betasFor();
        break;
      case 'mirror':
      case 'ghosts':
      case 'uncertainty':
        applyVisibility();
        break;
      default:
        break;
    }
    changed();
  };

  const reset = (): void => {
    Object.assign(settings, defaultSettings());
    backend.reset();
    betas = betasFor();
    panel.sync();
    for (const k of ['gizmoMode', 'leftTracked', 'uncertainty'] as const) onSetting(k);
    applyPreset('tpose');
    stage.frame(restBox());
  };

  const panel = createPanel(byId('panel'), settings, { changed: onSetting, preset: applyPreset, reset });
  characters = createCharacters(scene, body, byId('panel'), {
    changed: applyVisibility,
    showBody(pose, poseBetas) {
      body.skin(poseBetas, pose, view.positions, view.normals);
      view.commit();
    },
    playbackEnded: changed,
    status: (text) => hud.status(text),
  });
  const chars: Characters = characters;
  if (range) panel.setHeightRange(range[0], range[1], true);
  else panel.setHeightRange(1.5, 2.0, false);

  const setMode = (mode: DemoSettings['gizmoMode']): void => {
    settings.gizmoMode = mode;
    gizmos.setMode(mode);
    panel.sync();
  };
  window.addEventListener('keydown', (e) => {
    if (e.target instanceof HTMLInputElement || e.target instanceof HTMLSelectElement) return;
    if (e.key === 'w' || e.key === 'W') setMode('translate');
    else if (e.key === 'e' || e.key === 'E') setMode('rotate');
  });

  // The rest body's bounds frame the camera once; later poses keep the view steady.
  const restBox = (): THREE.Box3 => {
    const rest = body.restJoints(betas);
    // Room above the head for the reach-up preset.
    const h = rest[15 * 3 + 1] + 0.5;
    return new THREE.Box3(new THREE.Vector3(-0.9, 0, -0.3), new THREE.Vector3(0.9, h, 0.3));
  };

  // --- XR -------------------------------------------------------------------------------------------
  let mirrorPlaced = false;
  const savedCamera = { position: new THREE.Vector3(), target: new THREE.Vector3() };
  const calibrateButton = byId<HTMLButtonElement>('calibrate');
  const hands: Record<'left' | 'right', HandSource | 'none'> = { left: 'none', right: 'none' };
  // Squeezed standing straight: the height; with the arms held out level (a T-pose), the arm span too.
  const calibrate = (): void => {
    if (!range || !body.height) return;
    const headY = targets.pose('head').position[1];
    const span = tPoseSpan(headY);
    if (span === null) {
      settings.height = Math.round(body.height.forHead(headY, settings.shape) * 100) / 100;
    } else {
      const fit = body.height.forHeadAndArmSpan(headY, span);
      settings.height = Math.round(fit.height * 100) / 100;
      settings.shape.splice(0, fit.shape.length, ...fit.shape.map((v) => Math.round(v * 100) / 100));
    }
    xrSession?.setHeight(settings.height);
    panel.sync();
    onSetting('height'); // recomputes the betas from the height and the shape sliders
    hud.status(`calibrated: ${settings.height.toFixed(2)} m${span === null ? '' : `, arm span ${span.toFixed(2)} m`}`);
  };
  /** The wrists' distance while both hands are tracked, level with each other and below the head, at least 1 m apart. */
  const tPoseSpan = (headY: number): number | null => {
    if (hands.left === 'none' || hands.right === 'none') return null;
    const l = targets.pose('leftHand').position;
    const r = targets.pose('rightHand').position;
    const span = Math.hypot(l[0] - r[0], l[1] - r[1], l[2] - r[2]);
    const level = Math.abs(l[1] - r[1]) < 0.15 && Math.max(l[1], r[1]) < headY && Math.min(l[1], r[1]) > headY - 0.5;
    return level && span > 1 ? span : null;
  };
  calibrateButton.addEventListener('click', calibrate);

  xrSession = await setupXR(
    renderer,
    { vr: byId('enter-vr'), ar: byId('enter-ar'), note: byId('xr-note') },
    {
      started(mode: XrMode) {
        savedCamera.position.copy(camera.position);
        savedCamera.target.copy(orbit.target);
        orbit.enabled = false;
        gizmos.setVisible(false);
        targets.objects.head.visible = false; // it would sit inside the user's face
        scene.background = mode === 'immersive-ar' ? null : new THREE.Color(0x1d2126);
        stage.floor.visible = mode !== 'immersive-ar';
        calibrateButton.hidden = false;
        chars.setFirstPerson(camera, true);
        mirrorPlaced = false;
        applyVisibility();
        hud.status(mode === 'immersive-ar' ? 'AR session' : 'VR session');
      },
      ended() {
        camera.position.copy(savedCamera.position);
        orbit.target.copy(savedCamera.target);
        orbit.enabled = true;
        orbit.update();
        gizmos.setVisible(true);
        targets.objects.head.visible = true;
        scene.background = new THREE.Color(0x1d2126);
        stage.floor.visible = true;
        calibrateButton.hidden = true;
        chars.setFirstPerson(camera, false);
        hands.left = 'none';
        hands.right = 'none';
        settings.leftTracked = true;
        settings.rightTracked = true;
        panel.sync();
        onSetting('leftTracked');
        applyVisibility();
        hud.status('session ended');
      },
      squeeze: calibrate,
    },
  );

  // The feed arrives every XR frame; only real motion counts as a new input, so an idle user lets the
  // solver rest (and `settled()` resolve).
  const samePose = (a: TrackerPose, b: TrackerPose): boolean =>
    a.position.every((v, i) => Math.abs(v - b.position[i]) < 1e-5) && a.quaternion.every((v, i) => Math.abs(v - b.quaternion[i]) < 1e-5);
  const applyFeed = (feed: XrFeed): void => {
    let moved = false;
    if (!samePose(targets.pose('head'), feed.head)) {
      targets.set('head', feed.head);
      moved = true;
    }
    const apply = (name: 'leftHand' | 'rightHand', side: 'left' | 'right'): void => {
      const h = feed[name];
      const tracked = h.tracked;
      if (h.tracked && !samePose(targets.pose(name), h.pose)) {
        targets.set(name, h.pose);
        moved = true;
      }
      hands[side] = h.tracked ? h.source : 'none';
      const key = name === 'leftHand' ? 'leftTracked' : 'rightTracked';
      if (settings[key] !== tracked) {
        settings[key] = tracked;
        targets.setTracked(name, tracked);
        moved = true;
      }
    };
    apply('leftHand', 'left');
    apply('rightHand', 'right');
    if (!mirrorPlaced) {
      // The mirror goes in front of wherever the user looks when the session starts.
      const q = new THREE.Quaternion().fromArray(feed.head.quaternion);
      const forward = new THREE.Vector3(0, 0, -1).applyQuaternion(q);
      mirror.place(new THREE.Vector3().fromArray(feed.head.position), forward, 1.5);
      mirrorPlaced = true;
    }
    if (moved) changed();
  };

  const xr: XrSession = xrSession;

  // --- start ------------------------------------------------------------------------------------------
  applyPreset('tpose');
  stage.frame(restBox());
  applyVisibility();

  let ready = false;
  const waiters: Array<() => void> = [];
  renderer.setAnimationLoop((time: number, frame?: XRFrame) => {
    if (xr.presenting) {
      const feed = xr.read(frame);
      if (feed) applyFeed(feed);
      needsRender = true; // the headset moves every frame
    } else {
      orbit.update(); // dispatches 'change' while moving or damping
    }
    pump();
    if (chars.tick(time)) needsRender = true;
    if (needsRender) {
      needsRender = false;
      hud.tick(time);
      renderer.render(scene, camera);
    }
    if (!inFlight && solvedVersion === inputVersion) renderedVersion = solvedVersion;
    if (waiters.length && renderedVersion === inputVersion) for (const w of waiters.splice(0)) w();
    if (!ready && solveCount > 0 && renderedVersion === inputVersion) {
      ready = true;
      document.body.dataset.ready = 'true';
    }
  });

  // --- test hooks ---------------------------------------------------------------------------------------
  const snapshot = (): DemoSnapshot => {
    const poses = {} as Record<TrackerName, TrackerPose>;
    for (const t of TRACKERS) poses[t] = targets.pose(t);
    const solved = solvedInput as SolveInput | null;
    const asPose = (h: SolveInput['leftHand']): TrackerPose | null => ('position' in h ? h : null);
    const out = lastSolve as SolveOutput | null;
    return {
      ready,
      targets: poses,
      joints: shown ? Array.from((shown as BodyPose).joints) : null,
      modelJoints: out ? Array.from(out.model.joints) : null,
      uncertainty: out?.uncertainty ? Array.from(out.uncertainty) : null,
      solvedInput: solved ? { head: solved.head, leftHand: asPose(solved.leftHand), rightHand: asPose(solved.rightHand) } : null,
      solveCount,
      settings: structuredClone(settings),
      betas: Array.from(betas),
      coloured,
      ghostCount,
      feet: out?.feet ? structuredClone(out.feet) : null,
      usesWorker: backend.usesWorker,
      modelVersion: backend.modelVersion,
      xr: { presenting: xr.presenting, mode: xr.mode, supported: { ...xr.supported }, hands: { ...hands } },
      error: lastError,
      visible: { desktop: view.mesh.visible, firstPerson: view.firstPerson.visible, mirror: mirror.group.visible },
      character: chars.snapshot(),
    };
  };
  const screen = screenProbe(camera, renderer.domElement);
  const api: FlagDemoApi = {
    snapshot,
    settled(timeoutMs = 20_000) {
      return new Promise((resolve, reject) => {
        const timer = setTimeout(() => reject(new Error('demo did not settle')), timeoutMs);
        waiters.push(() => {
          clearTimeout(timer);
          resolve(snapshot());
        });
      });
    },
    project: (name) => screen.point(targets.objects[name].getWorldPosition(new THREE.Vector3())),
    handle: (name, part) => screen.gizmoHandle(gizmos.controls[name], targets.objects[name], part),
    bodyRect: () => screen.box(view.bounds()),
    setBodyVisible(v) {
      bodyVisible = v;
      applyVisibility();
    },
    setGizmosVisible(v) {
      gizmos.setVisible(v);
      targets.group.visible = v;
      invalidate();
    },
    apply(patch) {
      for (const [k, v] of Object.entries(patch) as Array<[keyof DemoSettings, never]>) {
        settings[k] = v;
        onSetting(k);
      }
      panel.sync();
    },
    preset: applyPreset,
    enterXR: (mode) => xr.start(mode),
    exitXR: () => xr.end(),
    calibrate,
    emulator,
  };
  window.__flagDemo = api;
}

main().catch((e: unknown) => {
  console.error(e);
});
