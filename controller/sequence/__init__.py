"""Motion sequences: the YAML file (`reader`) and its planned timeline (`timeline`)."""
