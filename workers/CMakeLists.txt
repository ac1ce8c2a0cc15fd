# workers/: job stages (pure functions of files) and a3d-worker, which runs them locally or
# leases them from a3d-server.
