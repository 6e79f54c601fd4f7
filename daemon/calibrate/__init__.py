"""Camera calibration for `gaitwatch calibrate`: ChArUco board, intrinsics, floor pose, check.

`board` describes, prints and detects the board; `frames` reads a video or
camera in memory; `intrinsics` and `floor` turn board detections into the
calibration TOML of the spec (written through `calibfile`, which uses
`gaitwatch.tracker.camera`); `check` prints what a person can verify.
"""
