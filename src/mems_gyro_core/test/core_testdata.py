"""Paths of the parameter files the core tests run on."""

import os

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..', '..'))
R1 = os.path.join(REPO, 'config', 'r1_paper.yaml')
VARIANT = os.path.join(REPO, 'config', 'variant_mismatch.yaml')
