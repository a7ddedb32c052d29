"""gcs-hybrid: a MAVLink ground-station offboard controller flying the hybrid quaternion
controller of Casau et al., "Robust Global Trajectory Tracking for a Class of Underactuated
Vehicles", from motion-capture pose."""

__version__ = "0.1.0"
