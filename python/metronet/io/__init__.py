"""Adapters between files and the core: the documents' schema (the core's
declarations), cell conversion and location of problems (`tables`), JSON and
Excel files, templates, safe writing of outputs, and plots."""
# Layer rule: may import the API modules and metronet._core; never cli.
