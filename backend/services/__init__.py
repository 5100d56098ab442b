"""Services: the logic between routers and storage / sim_core."""
