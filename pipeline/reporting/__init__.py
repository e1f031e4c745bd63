"""Figures and tables for people: training curves, prediction examples, success plots."""
