"""The three documents (docs/datamodel.md): a validated document to the
estimator and its results to sheets: `transform`, `network`, `pose`."""
# Layer rule: may import the API modules and metronet.io; never cli.
