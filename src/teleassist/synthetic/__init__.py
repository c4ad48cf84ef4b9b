"""Synthetic users: the paper's generative model as an input source, its episodes on the task, and raw sip-and-puff traces."""
