import os
from pathlib import Path

from setuptools import find_packages, setup

package_name = 'quad_run'
REPOSITORY = Path(__file__).resolve().parents[3]


def shipped(folder):
    """Every file under the repository's ``folder`` (config/, docs/) for share/quad_run/<folder>/,
    where quad_run.paths finds them in an install (paths relative to the working directory, as
    setuptools wants them)."""
    groups = {}
    for path in sorted((REPOSITORY / folder).rglob('*')):
        if path.is_file():
            target = str(Path('share', package_name, path.parent.relative_to(REPOSITORY)))
            groups.setdefault(target, []).append(os.path.relpath(path))
    return sorted(groups.items())


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        *shipped('config'),
        *shipped('docs'),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='quad-mrac maintainers',
    maintainer_email='maintainers@quad-mrac.invalid',
    description=open('package.xml').read().split('<description>')[1].split('</description>')[0],
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'quad-param-docs = quad_run.cli.param_docs:main',
        ],
    },
)
