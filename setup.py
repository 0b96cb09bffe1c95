"""Build hook (all metadata is in pyproject.toml): ship ``semsynth_envs.pth`` at the top of
site-packages, for regular and editable installs alike.

Why: gymnasium 1.x no longer loads ``gymnasium.envs`` entry-point plugins, so the one line in
that .pth (``import envs``, which is cheap and registers the SemSynth ids as soon as gymnasium
is imported) is what makes ``gymnasium.make("SemSynth/TactileExplore-v0")`` work right after
install without importing anything first. See envs/__init__.py.
"""

import os

from setuptools import setup
from setuptools.command.build_py import build_py
from setuptools.command.editable_wheel import editable_wheel

PTH = "semsynth_envs.pth"


class BuildPyWithPth(build_py):
    def run(self):
        super().run()
        self.copy_file(PTH, os.path.join(self.build_lib, PTH), preserve_mode=0)


class EditableWheelWithPth(editable_wheel):
    def _run_build_commands(self, dist_name, unpacked_wheel, build_lib, tmp_dir):
        out = super()._run_build_commands(dist_name, unpacked_wheel, build_lib, tmp_dir)
        self.copy_file(PTH, os.path.join(unpacked_wheel, PTH), preserve_mode=0)
        return out


setup(cmdclass={"build_py": BuildPyWithPth, "editable_wheel": EditableWheelWithPth})
