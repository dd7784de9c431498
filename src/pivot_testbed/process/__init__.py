"""`pivot process`: a raw capture folder -> a processed scene, in resumable stages.

`pipeline.process_capture(raw, scene_dir, ProcessConfig(...))` runs (or resumes) the stages frames,
measured, sfm, stats and write and returns a `ProcessReport`.
"""
