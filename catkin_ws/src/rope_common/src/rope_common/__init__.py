"""Code shared by the rope stack's Python packages: message conversions, validation, markers."""
