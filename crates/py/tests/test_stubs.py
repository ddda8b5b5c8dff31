"""The .pyi stubs describe the native module exactly: same public names, same kinds,
same class members, and the package ships py.typed."""

import ast
import inspect
import pathlib

import clothtool
from clothtool import _clothtool

STUB = pathlib.Path(clothtool.__file__).with_name("_clothtool.pyi")


def stub_tree():
    return ast.parse(STUB.read_text())


def public(names):
    return {n for n in names if not n.startswith("_")}


def stub_items():
    """Top-level stub names -> ("function" | "class" | "exception", node)."""
    items = {}
    for node in stub_tree().body:
        if isinstance(node, ast.FunctionDef):
            items[node.name] = ("function", node)
        elif isinstance(node, ast.ClassDef):
            bases = {ast.unparse(b) for b in node.bases}
            is_exc = bool(bases & {"Exception", "ClothtoolError"})
            items[node.name] = ("exception" if is_exc else "class", node)
    return {k: v for k, v in items.items() if not k.startswith("_")}


def kind(obj):
    if inspect.isclass(obj):
        return "exception" if issubclass(obj, BaseException) else "class"
    if callable(obj):
        return "function"
    return "value"


def test_stub_and_module_have_the_same_public_names_and_kinds():
    stubs = stub_items()
    module_names = public(dir(_clothtool))
    assert set(stubs) == module_names, (
        f"only in stub: {sorted(set(stubs) - module_names)}, "
        f"only in module: {sorted(module_names - set(stubs))}"
    )
    for name, (k, _) in stubs.items():
        assert kind(getattr(_clothtool, name)) == k, name
    assert set(clothtool.__all__) == module_names


def test_stub_classes_list_every_member_with_its_kind():
    for name, (k, node) in stub_items().items():
        if k != "class":
            continue
        cls = getattr(_clothtool, name)
        stubbed = {}
        for item in node.body:
            if isinstance(item, ast.FunctionDef):
                decorators = {ast.unparse(d) for d in item.decorator_list}
                stubbed[item.name] = "property" if "property" in decorators else "method"
        runtime = {
            n: ("property" if inspect.isdatadescriptor(v) else "method")
            for n, v in vars(cls).items()
            if not n.startswith("_") and (callable(v) or inspect.isdatadescriptor(v))
        }
        assert public(stubbed) == set(runtime), name
        for member, member_kind in runtime.items():
            assert stubbed[member] == member_kind, f"{name}.{member}"


def test_stub_functions_have_the_runtime_parameters():
    for name, (k, node) in stub_items().items():
        if k != "function":
            continue
        sig = inspect.signature(getattr(_clothtool, name))
        args = node.args
        stub_params = [a.arg for a in args.posonlyargs + args.args + args.kwonlyargs]
        assert stub_params == list(sig.parameters), name
        kwonly = {a.arg for a in args.kwonlyargs}
        runtime_kwonly = {p.name for p in sig.parameters.values()
                          if p.kind is inspect.Parameter.KEYWORD_ONLY}
        assert kwonly == runtime_kwonly, name


def test_package_is_typed():
    assert STUB.is_file()
    assert STUB.with_name("py.typed").is_file()


def test_every_public_function_documents_dtype_or_return():
    for name in public(dir(_clothtool)):
        obj = getattr(_clothtool, name)
        if kind(obj) == "function" and name != "version":
            assert obj.__doc__ and len(obj.__doc__) > 40, name
