"""The nonlinear Stevens & Lewis F-16, longitudinal axis: tables, engine, atmosphere,
equations of motion, trim and linearisation (book units inside, smcsq units at the
linear-plant boundary)."""
