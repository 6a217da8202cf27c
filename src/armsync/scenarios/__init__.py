"""Built-in scenario files (TOML), listed by ``armsync scenarios``."""
