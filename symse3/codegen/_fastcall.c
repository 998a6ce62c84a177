/* symse3._fastcall: one evaluation of a generated CasADi function from Python, in C.
 *
 * A Caller holds the address of a generated function f(arg, res, iw, w, mem) (symse3.codegen)
 * and the shapes of one item: for each input the accepted shape(s) and number of entries, for
 * each output the numpy shape. caller(x_1, ..., x_m) converts each x_i to a C-contiguous float64
 * array (no copy if it is one already), checks that it has the shape of one value (a vector
 * (n,) or (n, 1), a matrix (r, c), a scalar () or (1, 1)), evaluates f into new numpy arrays
 * and returns (y_1, ..., y_k): a float for a 1x1 output. It returns None, without evaluating,
 * when an input is not one value (the caller then takes its batch path). Pointer and work
 * arrays live on the stack of each call (a conversion may run Python code and let another
 * thread into the same Caller), so a Caller is safe from several threads.
 *
 * Matrices are row-major on both sides: the generated function reads and writes them so
 * (symse3._numeric), hence no transposes here.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#define MAX_IO 16
#define MAX_ARG 256      /* the generated code may use more argument slots than its inputs */
#define STACK_WORK 1024  /* work arrays up to this many entries live on the stack */
typedef long long casadi_int;
typedef int (*casadi_fn)(const double** arg, double** res, casadi_int* iw, double* w, int mem);

typedef struct {
  PyObject_HEAD
  casadi_fn f;
  int n_in, n_out;
  npy_intp in_rows[MAX_IO], in_cols[MAX_IO];   /* one value: (rows,) or (rows, 1) if cols == 0 */
  int out_ndim[MAX_IO];                         /* 0: a float */
  npy_intp out_dims[MAX_IO][2];
  npy_intp sz_arg, sz_res, sz_iw, sz_w;
} Caller;

static void Caller_dealloc(Caller* self) { Py_TYPE(self)->tp_free((PyObject*)self); }

/* Caller(address, inputs, outputs, sizes): inputs a tuple of (rows, cols) (cols 0: a vector or
   a scalar), outputs a tuple of numpy shapes (() for a float), sizes (sz_arg, sz_res, sz_iw,
   sz_w) of the generated function. */
static int Caller_init(Caller* self, PyObject* args, PyObject* kwds) {
  unsigned long long address;
  PyObject *inputs, *outputs;
  long long sz_arg, sz_res, sz_iw, sz_w;
  if (!PyArg_ParseTuple(args, "KO!O!(LLLL)", &address, &PyTuple_Type, &inputs, &PyTuple_Type,
                        &outputs, &sz_arg, &sz_res, &sz_iw, &sz_w))
    return -1;
  self->f = (casadi_fn)(uintptr_t)address;
  self->n_in = (int)PyTuple_GET_SIZE(inputs);
  self->n_out = (int)PyTuple_GET_SIZE(outputs);
  if (self->n_in > MAX_IO || self->n_out > MAX_IO || sz_arg < self->n_in ||
      sz_res < self->n_out || sz_arg > MAX_ARG || sz_res > MAX_ARG) {
    PyErr_SetString(PyExc_ValueError, "Caller: too many inputs, outputs or argument slots");
    return -1;
  }
  self->sz_arg = sz_arg;
  self->sz_res = sz_res;
  self->sz_iw = sz_iw;
  self->sz_w = sz_w;
  for (int i = 0; i < self->n_in; ++i) {
    long long r, c;
    if (!PyArg_ParseTuple(PyTuple_GET_ITEM(inputs, i), "LL", &r, &c)) return -1;
    self->in_rows[i] = r;
    self->in_cols[i] = c;
  }
  for (int j = 0; j < self->n_out; ++j) {
    PyObject* shape = PyTuple_GET_ITEM(outputs, j);
    if (!PyTuple_Check(shape) || PyTuple_GET_SIZE(shape) > 2) {
      PyErr_SetString(PyExc_ValueError, "Caller: an output shape is a tuple of 0 to 2 ints");
      return -1;
    }
    self->out_ndim[j] = (int)PyTuple_GET_SIZE(shape);
    for (int d = 0; d < self->out_ndim[j]; ++d)
      self->out_dims[j][d] = PyLong_AsSsize_t(PyTuple_GET_ITEM(shape, d));
    if (PyErr_Occurred()) return -1;
  }
  return 0;
}

/* whether a (C-contiguous, float64) array has the shape of one value of input i */
static int one_value(const Caller* self, int i, PyArrayObject* a) {
  int nd = PyArray_NDIM(a);
  const npy_intp* dims = PyArray_DIMS(a);
  npy_intp r = self->in_rows[i], c = self->in_cols[i];
  if (c == 0 && r == 1) return nd == 0 || (nd == 2 && dims[0] == 1 && dims[1] == 1);
  if (c == 0) return (nd == 1 && dims[0] == r) || (nd == 2 && dims[0] == r && dims[1] == 1);
  return nd == 2 && dims[0] == r && dims[1] == c;
}

static PyObject* Caller_call(Caller* self, PyObject* args, PyObject* kwds) {
  PyArrayObject* in[MAX_IO];
  PyObject* out[MAX_IO];
  double scalar[MAX_IO];
  const double* arg[MAX_ARG] = {0};
  double* res[MAX_ARG] = {0};
  casadi_int iw_stack[STACK_WORK];
  double w_stack[STACK_WORK];
  casadi_int* iw = self->sz_iw <= STACK_WORK ? iw_stack : PyMem_Malloc(sizeof(casadi_int) *
                                                                      self->sz_iw);
  double* w = self->sz_w <= STACK_WORK ? w_stack : PyMem_Malloc(sizeof(double) * self->sz_w);
  PyObject* result = NULL;
  int n_in = 0, n_out = 0;
  if (iw == NULL || w == NULL) {
    PyErr_NoMemory();
    goto done;
  }
  if (PyTuple_GET_SIZE(args) != self->n_in) {
    PyErr_Format(PyExc_TypeError, "expected %d arguments, got %zd", self->n_in,
                 PyTuple_GET_SIZE(args));
    goto done;
  }
  for (; n_in < self->n_in; ++n_in) {
    in[n_in] = (PyArrayObject*)PyArray_FROMANY(PyTuple_GET_ITEM(args, n_in), NPY_DOUBLE, 0, 0,
                                               NPY_ARRAY_IN_ARRAY);
    if (in[n_in] == NULL) {  /* not numbers: the Python path says what was expected */
      PyErr_Clear();
      result = Py_NewRef(Py_None);
      goto done;
    }
    if (!one_value(self, n_in, in[n_in])) {  /* a batch, or a wrong shape: the Python path */
      ++n_in;
      result = Py_NewRef(Py_None);
      goto done;
    }
    arg[n_in] = (const double*)PyArray_DATA(in[n_in]);
  }
  for (; n_out < self->n_out; ++n_out) {
    if (self->out_ndim[n_out] == 0) {  /* a 1x1 output: a float */
      out[n_out] = NULL;
      res[n_out] = &scalar[n_out];
      continue;
    }
    out[n_out] = PyArray_SimpleNew(self->out_ndim[n_out], self->out_dims[n_out], NPY_DOUBLE);
    if (out[n_out] == NULL) goto done;
    res[n_out] = (double*)PyArray_DATA((PyArrayObject*)out[n_out]);
  }
  if (self->f(arg, res, iw, w, 0)) {
    PyErr_SetString(PyExc_RuntimeError, "the generated code failed");
    goto done;
  }
  result = PyTuple_New(self->n_out);
  if (result == NULL) goto done;
  for (int j = 0; j < self->n_out; ++j) {
    PyObject* y = out[j] ? Py_NewRef(out[j]) : PyFloat_FromDouble(scalar[j]);
    if (y == NULL) {
      Py_CLEAR(result);
      goto done;
    }
    PyTuple_SET_ITEM(result, j, y);
  }
done:
  for (int i = 0; i < n_in; ++i) Py_XDECREF(in[i]);
  for (int j = 0; j < n_out; ++j) Py_XDECREF(out[j]);
  if (iw != iw_stack) PyMem_Free(iw);
  if (w != w_stack) PyMem_Free(w);
  return result;
}

static PyTypeObject CallerType = {
  PyVarObject_HEAD_INIT(NULL, 0)
  .tp_name = "symse3._fastcall.Caller",
  .tp_basicsize = sizeof(Caller),
  .tp_flags = Py_TPFLAGS_DEFAULT,
  .tp_doc = "One evaluation of a generated CasADi function (see the module's source).",
  .tp_new = PyType_GenericNew,
  .tp_init = (initproc)Caller_init,
  .tp_dealloc = (destructor)Caller_dealloc,
  .tp_call = (ternaryfunc)Caller_call,
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_fastcall",
                                    "One evaluation of a generated CasADi function.", -1, NULL,
                                    NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__fastcall(void) {
  import_array();
  if (PyType_Ready(&CallerType) < 0) return NULL;
  PyObject* m = PyModule_Create(&module);
  if (m == NULL) return NULL;
  Py_INCREF(&CallerType);
  if (PyModule_AddObject(m, "Caller", (PyObject*)&CallerType) < 0) {
    Py_DECREF(&CallerType);
    Py_DECREF(m);
    return NULL;
  }
  return m;
}
