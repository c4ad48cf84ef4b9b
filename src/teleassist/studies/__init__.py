"""Readers for data of earlier studies, in their own formats."""
