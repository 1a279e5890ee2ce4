"""The store's API routes, one module per group of records."""
