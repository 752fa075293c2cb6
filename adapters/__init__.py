"""Vehicle and pose-source adapters, installed as ``gcs.adapters``."""
