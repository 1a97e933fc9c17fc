"""One algorithm per module; each exposes ``make``, ``Config``, ``default_config``, ``FAMILY``."""
