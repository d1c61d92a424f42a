"""RegenLab web service: HTTP API, accounts, storage and job dispatch around the core."""
