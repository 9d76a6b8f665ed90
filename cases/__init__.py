"""The shipped case files, installed as the data package ``scabench._shipped``.

Not code: this file makes the folder a regular package, so that an installed wheel and an editable
checkout both find the TOML files here through ``importlib.resources`` (see ``scabench/resources.py``).
"""
