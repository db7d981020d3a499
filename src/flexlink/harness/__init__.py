"""The validation harness: scenarios (data under harness/), an independent reference solver,
isolated FMU runs through fmpy, error metrics and reports for people (terminal, HTML) and CI
(JUnit, exit status)."""
