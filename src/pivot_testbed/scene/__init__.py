"""The scene model: `scene.json` (`model.Scene`, validated on load by `io.load_scene`, written by
`io.save_scene`), its vocabulary (`enums`), pose conditions (`conditions.select_pose`) and statistics
(`stats.with_statistics`)."""
