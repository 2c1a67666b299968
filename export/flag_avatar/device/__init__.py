"""A headset's view of a body: where its viewer and controllers sit on the shipped body (eyes, grips), the
library's device conventions and height calibration mirrored, and the seeded generator of device-realistic
observations the evaluation and training use."""
