"""Studies built on the model, the planner and the engine: the report's verification scenarios,
the MuJoCo model's validation, cross-validation of contact forces, regions of attraction and the
analytic closed loop. Controllers come in as arguments; nothing here imports them."""
