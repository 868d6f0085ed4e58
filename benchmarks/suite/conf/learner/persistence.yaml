# The next perception is the current one (pbga_torch.baselines.Persistence): for the
# recorded and stream tasks, whose first inputs are the current perception.
name: persistence
