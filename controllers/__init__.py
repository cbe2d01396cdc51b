"""Feedback for the Butterfly Robot: transverse coordinates, Riccati solvers, Floquet analysis."""
