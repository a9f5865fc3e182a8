"""The services: one thin adapter per service (``services/<name>/``) on top of imocap.core and imocap.bus."""
