from catkin_pkg.python_setup import generate_distutils_setup
from setuptools import setup

setup(
    **generate_distutils_setup(
        packages=[
            "rope_learning",
            "rope_learning.dynamics",
            "rope_learning.finetuning",
            "rope_learning.image_loss",
            "rope_learning.perception",
            "rope_learning.training",
        ],
        package_dir={"": "src"},
    )
)
