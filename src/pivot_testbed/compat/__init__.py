"""PIVOT v1's files: calibration (`v1_calibration`), trajectory metadata (`v1_metadata`), processed scenes
(`v1_scene`), and the importer of a v1 scene into a scene folder (`v1_import.import_v1_scene`,
`pivot import-v1`)."""
