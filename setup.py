"""Package set-up for cable_vernier (ament_python layout, also pip-installable)."""
from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'cable_vernier'


def share(pattern):
    """Data files under share/cable_vernier, keeping their folder."""
    files = [f for f in glob(pattern, recursive=True) if os.path.isfile(f)]
    by_dir = {}
    for f in files:
        by_dir.setdefault(os.path.dirname(f), []).append(f)
    return [(os.path.join('share', package_name, d), fs) for d, fs in sorted(by_dir.items())]


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench']),
    package_data={package_name: ['data/*']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ] + share('config/**/*.yaml') + share('config/**/*.dbc') + share('config/**/*.xml')
    + share('config/**/*.eds')
    + share('launch/*.py'),
    # rosbags: only its public API is used (Reader/Writer, typesys), tested with 0.11.9; the
    # mcap packages write a bag as another tool would, for the tests; numpy below 2.5: the
    # golden test's arrays are exact. canopen: the CANopen path of can_bridge and its simulated
    # CiA 406/402 devices, public API only (Network, RemoteNode, LocalNode), tested with 2.4.1.
    install_requires=['setuptools', 'numpy>=2.0,<2.5', 'pyyaml', 'python-can', 'cantools',
                      'matplotlib', 'rosbags>=0.11.9,<0.12', 'canopen>=2.4,<2.5'],
    extras_require={'test': ['pytest', 'hypothesis', 'mcap>=1.6,<2',
                             'mcap-ros2-support>=0.6,<0.7']},
    zip_safe=True,
    maintainer='cable_vernier developers',
    maintainer_email='dev@cable-vernier.invalid',
    description='Cable length measurement for CDPR with coloured marks and the Vernier '
                'principle.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'cable-vernier = cable_vernier.cli:main',
            'winch_estimator = cable_vernier.ros.estimator_node:main',
            'winch_sim = cable_vernier.ros.sim_node:main',
            'can_bridge = cable_vernier.can.bridge_node:main',
            'cdpr_monitor = cable_vernier.ros.monitor_node:main',
        ],
    },
)
