"""The MuJoCo engine: the MJCF builder, the tangent-box contact core (one implementation for one
simulation or many), the runtime, batches, episodes and sweeps with one termination rule, the
simulated camera and video. Takes any controller through a small protocol; never imports
planning or controllers."""
