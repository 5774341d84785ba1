"""An example task defined outside skillprior: stack a held block on another block.

``StackTask`` (:mod:`stack_blocks.task`) is what ``task=stack_blocks.task:StackTask`` (with this
folder's parent on ``PYTHONPATH``) or ``task=stack_blocks`` (after ``pip install -e
examples/stack_blocks``) resolves to in the skillprior commands.
"""

from stack_blocks.task import StackTask

__all__ = ["StackTask"]
