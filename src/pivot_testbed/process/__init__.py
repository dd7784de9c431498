"""`pivot process`: a raw capture folder -> a processed scene, in resumable stages."""
