"""Numerical building blocks: dense SPD algebra, Clarabel plumbing, a small SQP."""
