"""Where the workbench's files are: the checkout, the engine package, icons."""
import os

PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))
ROOT_DIR = os.path.dirname(PACKAGE_DIR)
ICON_DIR = os.path.join(PACKAGE_DIR, "resources", "icons")


def icon(name):
    return os.path.join(ICON_DIR, name)
