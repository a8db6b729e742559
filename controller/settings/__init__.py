"""Configuration: the head model (`model`), its YAML file (`head_file`) and the one located-YAML reader
(`yaml_reader`) that configuration and sequence files share."""
