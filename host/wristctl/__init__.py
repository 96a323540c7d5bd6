"""wristctl: control stack for a tendon-driven soft continuum wrist."""
__version__ = "0.1.0"
