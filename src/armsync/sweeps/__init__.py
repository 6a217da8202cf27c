"""Built-in example sweep files (TOML), run with ``armsync sweep NAME --out DIR``."""
