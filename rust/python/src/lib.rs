// placeholder until the binding is written
