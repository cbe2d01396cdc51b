"""Motion planning with virtual holonomic constraints (the report's chapter 3): VHC families and
named presets, reduced dynamics, periodic orbits, feasibility, orbit design and figures."""
