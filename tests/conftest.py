"""Shared test settings: headless rendering and quiet GLFW."""

import os
import warnings

os.environ.setdefault('MUJOCO_GL', 'egl')
warnings.filterwarnings('ignore', message='.*DISPLAY environment variable.*')
