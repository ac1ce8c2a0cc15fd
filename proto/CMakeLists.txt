# The API contract (attention3d.v1) is not written yet; see proto/README.md.
