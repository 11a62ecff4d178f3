"""descent-pyg: DESCENT airport surface movement prediction on PyTorch Geometric."""

from setuptools import find_packages, setup

setup(
    name="descent-pyg",
    version="0.1.0",
    description="Directed Edge Scene Encoding for Airport Surface Movement Prediction (PyG)",
    long_description=open("README.md", encoding="utf-8").read(),
    long_description_content_type="text/markdown",
    python_requires=">=3.10",
    # The repository's configs/ ships inside the package as descent_pyg/configs (one copy, read by
    # descent_pyg.core.config_files).
    packages=find_packages(include=["descent_pyg", "descent_pyg.*"]) + ["descent_pyg.configs"],
    package_dir={"descent_pyg.configs": "configs"},
    package_data={"descent_pyg": ["assets/*", "assets/maps/*.osm.gz", "assets/airports/*.yaml",
                                 "live/web/static/*"],
                  "descent_pyg.configs": ["cpu/*.yaml", "paper/*.yaml"]},
    include_package_data=True,
    install_requires=[
        "torch>=2.2,<3",
        "torch-geometric>=2.5,<3",
        "numpy>=1.24,<3",
        "scipy>=1.10,<2",
        "networkx>=3.0,<4",
        "pyyaml>=6.0,<7",
    ],
    extras_require={
        "viz": ["matplotlib>=3.7,<4"],
        "test": ["pytest>=7,<10", "pytest-xdist>=3,<4", "geographiclib>=2.0,<3", "matplotlib>=3.7,<4",
                 "selenium>=4.20,<5"],
    },
    entry_points={"console_scripts": ["descent=descent_pyg.cli.main:main"]},
)
