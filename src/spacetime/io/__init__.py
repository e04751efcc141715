"""Files: scene files (TOML); later glTF, BVH and CSV."""
