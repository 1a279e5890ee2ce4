"""What the tests share: one way to run a real service process (`services`) and one set of
payload factories (`factories`)."""
