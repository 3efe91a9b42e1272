"""Code generation: symbolic kinematics (CasADi SX from a pinocchio.Model), a C89 emitter with a
clean API, compilation and a ctypes loader (paper §IV-B, DESIGN §8)."""

from hybrid_collision.codegen.build import (
    STRICT_FLAGS,
    BuildResult,
    CompileError,
    check_strict,
    compile_c,
    find_compiler,
)
from hybrid_collision.codegen.emit import ArgSpec, FunctionSpec, GeneratedCode, emit_c
from hybrid_collision.codegen.generate import generate_c
from hybrid_collision.codegen.kinematics import JointAxis, SymbolicKinematics, joint_axis
from hybrid_collision.codegen.loader import CompiledDistances, CompiledModel
from hybrid_collision.codegen.naming import c_prefix
from hybrid_collision.codegen.timing import CTiming, machine_name, time_c

__all__ = [
    "STRICT_FLAGS", "ArgSpec", "BuildResult", "CTiming", "CompileError", "CompiledDistances", "CompiledModel",
    "FunctionSpec", "GeneratedCode", "JointAxis", "SymbolicKinematics", "c_prefix", "check_strict", "compile_c",
    "emit_c", "find_compiler", "generate_c", "joint_axis", "machine_name", "time_c",
]
