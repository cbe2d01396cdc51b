"""Sensing as on the real robot: the ball estimator, the camera model and output feedback.

Imports only the model layer (and the infrastructure); the rendered camera that feeds it lives in
:mod:`butterfly_mj.mujoco.camera`.
"""
