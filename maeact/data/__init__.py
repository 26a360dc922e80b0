"""Demonstrations: ACT-layout episode files, scripted collection, and the training dataset."""
