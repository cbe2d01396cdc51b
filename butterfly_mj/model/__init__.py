"""The analytic robot: parameters, the rim, the ball-centre geometry, the Lagrange models in
generalized and excessive coordinates, and their simulators. Imports only the package's
infrastructure (:mod:`butterfly_mj.errors`, :mod:`butterfly_mj.io`)."""
