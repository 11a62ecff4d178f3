"""Surface-traffic simulator on the real airfields, writing the real Amelia-10 on-disk layout."""
