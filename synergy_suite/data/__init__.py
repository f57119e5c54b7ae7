"""Where grasp data come from: ContactDB contact maps and the dataset files."""
