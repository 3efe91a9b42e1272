/* The thin CPython entry into a compiled hybrid-collision model (hybrid_collision.codegen.fastcall).
 *
 * A Kernel holds the addresses of one generated library's <p>_distances, <p>_distances_only and
 * <p>_safety_torque and the sizes; each method takes one configuration as a float64 numpy array,
 * calls the C function directly and returns new arrays, or the result object
 * result(d, J or None, pair_names, units), or fills given arrays. Anything off the fast path
 * (another dtype or shape, a batch, a non-finite value) returns None or False and leaves the
 * caller to its general path, which validates and names the culprit. */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>
#include <structmember.h>

#ifdef Py_T_OBJECT_EX
#define HC_T_OBJECT_EX Py_T_OBJECT_EX
#else
#define HC_T_OBJECT_EX T_OBJECT_EX
#endif

typedef int (*q_to_dj)(const double *, double *, double *);
typedef int (*q_to_d)(const double *, double *);
typedef int (*qv_to_tau)(const double *, const double *, double *);

typedef struct {
    PyObject_HEAD
    q_to_dj distances;
    q_to_d distances_only;
    qv_to_tau torque;
    npy_intp nq, full_nq, npairs;
    PyObject *owner; /* keeps the loaded library alive as long as its function addresses are used */
    PyObject *result, *pair_names, *units; /* result(d, J, pair_names, units), or NULL: plain arrays */
    Py_ssize_t slots[4]; /* offsets of result's four slots, when it is a class with exactly those */
    int use_slots;
} Kernel;

static const char *const result_fields[4] = {"distances", "jacobians", "pair_names", "units"};

/* Offsets of the object slots distances, jacobians, pair_names, units of a __slots__ class (filled
 * directly: no __init__ call per result); 0 when result is something else. */
static int find_slots(PyObject *result, Py_ssize_t offsets[4])
{
    int k, ok;
    if (!PyType_Check(result) || ((PyTypeObject *)result)->tp_dictoffset != 0) return 0;
    for (k = 0; k < 4; ++k) {
        PyObject *descr = PyObject_GetAttrString(result, result_fields[k]);
        PyMemberDef *member;
        if (descr == NULL) {
            PyErr_Clear();
            return 0;
        }
        if (Py_TYPE(descr) != &PyMemberDescr_Type) {
            Py_DECREF(descr);
            return 0;
        }
        member = ((PyMemberDescrObject *)descr)->d_member;
        ok = member->type == HC_T_OBJECT_EX;
        offsets[k] = member->offset;
        Py_DECREF(descr);
        if (!ok) return 0;
    }
    return 1;
}

static void *as_pointer(PyObject *address)
{
    if (address == Py_None) return NULL;
    return PyLong_AsVoidPtr(address);
}

static int Kernel_init(Kernel *self, PyObject *args, PyObject *kwds)
{
    PyObject *dist, *only, *torque, *owner, *result = Py_None, *pair_names = Py_None, *units = Py_None;
    Py_ssize_t nq, full_nq, npairs;
    static char *names[] = {"distances", "distances_only", "safety_torque", "nq", "full_nq", "npairs",
                            "owner", "result", "pair_names", "units", NULL};
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OOOnnnO|OOO", names, &dist, &only, &torque, &nq, &full_nq,
                                     &npairs, &owner, &result, &pair_names, &units))
        return -1;
    if (result != Py_None && !PyCallable_Check(result)) {
        PyErr_SetString(PyExc_TypeError, "Kernel: result must be callable or None");
        return -1;
    }
    if (nq < 1 || full_nq < nq || npairs < 1) {
        PyErr_SetString(PyExc_ValueError, "Kernel: need nq >= 1, full_nq >= nq and npairs >= 1");
        return -1;
    }
    self->distances = (q_to_dj)as_pointer(dist);
    if (self->distances == NULL) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "Kernel: the distances function is required");
        return -1;
    }
    self->distances_only = (q_to_d)as_pointer(only);
    self->torque = (qv_to_tau)as_pointer(torque);
    if (PyErr_Occurred()) return -1;
    self->nq = nq;
    self->full_nq = full_nq;
    self->npairs = npairs;
    Py_INCREF(owner);
    Py_XSETREF(self->owner, owner);
    if (result != Py_None) {
        Py_INCREF(result);
        Py_INCREF(pair_names);
        Py_INCREF(units);
        Py_XSETREF(self->result, result);
        Py_XSETREF(self->pair_names, pair_names);
        Py_XSETREF(self->units, units);
        self->use_slots = find_slots(result, self->slots);
    }
    return 0;
}

static void Kernel_dealloc(Kernel *self)
{
    Py_XDECREF(self->owner);
    Py_XDECREF(self->result);
    Py_XDECREF(self->pair_names);
    Py_XDECREF(self->units);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

/* A readable, aligned, contiguous, native float64 vector of one of the given lengths, else NULL. */
static const double *vector_data(PyObject *x, npy_intp n1, npy_intp n2, npy_intp *length)
{
    PyArrayObject *a;
    if (!PyArray_Check(x)) return NULL;
    a = (PyArrayObject *)x;
    if (PyArray_NDIM(a) != 1 || PyArray_TYPE(a) != NPY_DOUBLE || !PyArray_ISCARRAY_RO(a)) return NULL;
    *length = PyArray_DIM(a, 0);
    if (*length != n1 && *length != n2) return NULL;
    return (const double *)PyArray_DATA(a);
}

/* A writeable, aligned, contiguous, native float64 array of exactly n values, else NULL. */
static double *output_data(PyObject *x, npy_intp n)
{
    PyArrayObject *a;
    if (!PyArray_Check(x)) return NULL;
    a = (PyArrayObject *)x;
    if (PyArray_TYPE(a) != NPY_DOUBLE || !PyArray_ISCARRAY(a) || PyArray_SIZE(a) != n) return NULL;
    return (double *)PyArray_DATA(a);
}

/* The actuated part of q (n or full nq values; a floating-base part must be finite), else NULL. */
static const double *q_data(Kernel *self, PyObject *q)
{
    npy_intp length, k;
    const double *x = vector_data(q, self->nq, self->full_nq, &length);
    if (x == NULL || length == self->nq) return x;
    for (k = 0; k < length - self->nq; ++k) {
        if (!(x[k] - x[k] == 0)) return NULL;
    }
    return x + (length - self->nq);
}

static PyObject *new_vector(npy_intp n)
{
    return PyArray_SimpleNew(1, &n, NPY_DOUBLE);
}

static PyObject *new_matrix(npy_intp rows, npy_intp cols)
{
    npy_intp dims[2];
    dims[0] = rows;
    dims[1] = cols;
    return PyArray_SimpleNew(2, dims, NPY_DOUBLE);
}

#define DATA(o) ((double *)PyArray_DATA((PyArrayObject *)(o)))

/* result(d, J, pair_names, units), or (d, J) without a result type; steals d and J. */
static PyObject *finish(Kernel *self, PyObject *d, PyObject *J)
{
    PyObject *out;
    if (self->use_slots) {
        PyTypeObject *type = (PyTypeObject *)self->result;
        PyObject *values[4];
        int k;
        out = type->tp_alloc(type, 0);
        if (out != NULL) {
            values[0] = d;
            values[1] = J;
            values[2] = self->pair_names;
            values[3] = self->units;
            for (k = 0; k < 4; ++k) {
                Py_INCREF(values[k]);
                *(PyObject **)((char *)out + self->slots[k]) = values[k];
            }
        }
    } else if (self->result != NULL) {
        PyObject *args[4];
        args[0] = d;
        args[1] = J;
        args[2] = self->pair_names;
        args[3] = self->units;
        out = PyObject_Vectorcall(self->result, args, 4, NULL);
    } else {
        out = PyTuple_Pack(2, d, J);
    }
    Py_DECREF(d);
    Py_DECREF(J);
    return out;
}

/* evaluate(q) -> result(d, J, ...) or (d, J); None off the fast path */
static PyObject *Kernel_evaluate(Kernel *self, PyObject *q)
{
    PyObject *d, *J;
    const double *x = q_data(self, q);
    if (x == NULL) Py_RETURN_NONE;
    d = new_vector(self->npairs);
    J = new_matrix(self->npairs, self->nq);
    if (d == NULL || J == NULL) {
        Py_XDECREF(d);
        Py_XDECREF(J);
        return NULL;
    }
    if (self->distances(x, DATA(d), DATA(J)) != 0) {
        Py_DECREF(d);
        Py_DECREF(J);
        Py_RETURN_NONE;
    }
    return finish(self, d, J);
}

/* evaluate_into(q, d, J) -> True, or False off the fast path (outputs untouched) */
static PyObject *Kernel_evaluate_into(Kernel *self, PyObject *const *args, Py_ssize_t nargs)
{
    const double *x;
    double *d, *J;
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "evaluate_into(q, d, J)");
        return NULL;
    }
    x = q_data(self, args[0]);
    d = output_data(args[1], self->npairs);
    J = output_data(args[2], self->npairs * self->nq);
    if (x == NULL || d == NULL || J == NULL) Py_RETURN_FALSE;
    if (self->distances(x, d, J) != 0) Py_RETURN_FALSE;
    Py_RETURN_TRUE;
}

/* distances(q) -> result(d, None, ...) or d; None off the fast path */
static PyObject *Kernel_distances(Kernel *self, PyObject *q)
{
    PyObject *d;
    const double *x = q_data(self, q);
    if (x == NULL || self->distances_only == NULL) Py_RETURN_NONE;
    d = new_vector(self->npairs);
    if (d == NULL) return NULL;
    if (self->distances_only(x, DATA(d)) != 0) {
        Py_DECREF(d);
        Py_RETURN_NONE;
    }
    if (self->result == NULL) return d;
    Py_INCREF(Py_None);
    return finish(self, d, Py_None);
}

/* distances_into(q, d) -> True, or False off the fast path */
static PyObject *Kernel_distances_into(Kernel *self, PyObject *const *args, Py_ssize_t nargs)
{
    const double *x;
    double *d;
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "distances_into(q, d)");
        return NULL;
    }
    x = q_data(self, args[0]);
    d = output_data(args[1], self->npairs);
    if (x == NULL || d == NULL || self->distances_only == NULL) Py_RETURN_FALSE;
    if (self->distances_only(x, d) != 0) Py_RETURN_FALSE;
    Py_RETURN_TRUE;
}

/* torque(q, v) -> tau or None;  torque(q, v, tau) -> True / False */
static PyObject *Kernel_torque(Kernel *self, PyObject *const *args, Py_ssize_t nargs)
{
    const double *x, *v;
    double *tau;
    npy_intp length;
    PyObject *out = NULL;
    if (nargs != 2 && nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "torque(q, v[, tau])");
        return NULL;
    }
    x = q_data(self, args[0]);
    v = vector_data(args[1], self->nq, self->nq, &length);
    if (x == NULL || v == NULL || self->torque == NULL) {
        if (nargs == 3) Py_RETURN_FALSE;
        Py_RETURN_NONE;
    }
    if (nargs == 3) {
        tau = output_data(args[2], self->nq);
        if (tau == NULL || self->torque(x, v, tau) != 0) Py_RETURN_FALSE;
        Py_RETURN_TRUE;
    }
    out = new_vector(self->nq);
    if (out == NULL) return NULL;
    if (self->torque(x, v, DATA(out)) != 0) {
        Py_DECREF(out);
        Py_RETURN_NONE;
    }
    return out;
}

static PyMethodDef Kernel_methods[] = {
    {"evaluate", (PyCFunction)Kernel_evaluate, METH_O, "evaluate(q) -> result or (d, J); None off the fast path"},
    {"evaluate_into", (PyCFunction)(void (*)(void))Kernel_evaluate_into, METH_FASTCALL,
     "evaluate_into(q, d, J) -> True, or False off the fast path"},
    {"distances", (PyCFunction)Kernel_distances, METH_O, "distances(q) -> result or d; None off the fast path"},
    {"distances_into", (PyCFunction)(void (*)(void))Kernel_distances_into, METH_FASTCALL,
     "distances_into(q, d) -> True, or False off the fast path"},
    {"torque", (PyCFunction)(void (*)(void))Kernel_torque, METH_FASTCALL,
     "torque(q, v) -> tau or None; torque(q, v, tau) -> True or False"},
    {NULL, NULL, 0, NULL}};

static PyTypeObject KernelType = {
    PyVarObject_HEAD_INIT(NULL, 0) "_hc_fastcall.Kernel", /* tp_name */
    sizeof(Kernel),                                        /* tp_basicsize */
};

static struct PyModuleDef fastcall_module = {
    PyModuleDef_HEAD_INIT, "_hc_fastcall", "Thin calls into compiled hybrid-collision kernels.", -1, NULL,
};

PyMODINIT_FUNC PyInit__hc_fastcall(void)
{
    PyObject *m;
    import_array();
    KernelType.tp_flags = Py_TPFLAGS_DEFAULT;
    KernelType.tp_doc = "Kernel(distances, distances_only, safety_torque, nq, full_nq, npairs, owner"
                        "[, result, pair_names, units])";
    KernelType.tp_new = PyType_GenericNew;
    KernelType.tp_init = (initproc)Kernel_init;
    KernelType.tp_dealloc = (destructor)Kernel_dealloc;
    KernelType.tp_methods = Kernel_methods;
    if (PyType_Ready(&KernelType) < 0) return NULL;
    m = PyModule_Create(&fastcall_module);
    if (m == NULL) return NULL;
    Py_INCREF(&KernelType);
    if (PyModule_AddObject(m, "Kernel", (PyObject *)&KernelType) < 0) {
        Py_DECREF(&KernelType);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
