"""Policies as a user meets them: the named tasks, each with one config and one shipped policy file."""
