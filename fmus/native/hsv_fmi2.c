/* hsv_fmi2.c -- the FMI 2.0 co-simulation library of the hsv-cosim FMUs.
 *
 * Replaces the C++ export library that PythonFMU 0.7.0 ships prebuilt
 * (libpythonfmu-export.so), which corrupts the Python heap.  It drives the same Python side:
 * the slave class of the FMU's script (a pythonfmu.Fmi2Slave subclass) and the methods
 * PythonFMU's wrapper calls (setup_experiment, do_step, get_real, ..., _get_fmu_state,
 * _fmu_state_to_bytes), so pythonfmu stays the framework and the builder; only the binary in
 * binaries/linux64 is this one.  What it does differently, each a defect measured in the
 * PythonFMU library (docs/fmus.md, "The FMI library"):
 *
 *  1. It owns exactly the references it takes.  PythonFMU's class lookup releases the
 *     module's __dict__, a borrowed reference, at every fmi2Instantiate: after N instances the
 *     dict's count is N short of its holders, and the interpreter frees it while the module
 *     and its functions still use it (measured: 30 counted against 36 holders after 6
 *     instances); at interpreter exit that is the "corrupted double-linked list" abort.  Its
 *     error path releases the slave, its class and its log queue and keeps using them.
 *  2. It imports the slave's module once.  PythonFMU executes the whole script again in a
 *     fresh namespace at every instantiation (new classes and functions that stay alive).
 *  3. A Python exception in a call gives fmi2Error (the instance may be reset, restored or
 *     freed), not fmi2Fatal; fmi2Fatal is kept for a Python that cannot be started.  A
 *     KeyboardInterrupt raised inside the slave is handed back to the host's interpreter
 *     (PyErr_SetInterrupt), so a Python host sees the user's Ctrl-C once the call returns.
 *  4. Every message goes to the logger with a category (never NULL) and as a format string
 *     with its '%' doubled (PythonFMU passed the text itself as the printf format).
 *     fmi2Error and fmi2Fatal messages are always passed on; the others when logging is on
 *     (fmi2Instantiate's loggingOn, fmi2SetDebugLogging, with its category filter).
 *  5. It keeps a Python thread state alive for each thread that Python did not create (a C
 *     or C++ host's threads): PythonFMU's PyGILState_Ensure/Release around every call created
 *     and deleted one each time on such a thread, ~7 us per call.
 *  6. It never finalizes the interpreter.  When it started Python itself (a C host), the
 *     interpreter lives until the process ends; PythonFMU's Py_Finalize at library unload
 *     crashed C hosts in the teardown of numpy and scipy.
 *  7. fmi2GetFMUstate honours a state passed in to be overwritten, fmi2SetFMUstate no longer
 *     leaks its result, and fmi2Instantiate checks the GUID (resources/fmu_guid.txt, written
 *     by the build).
 *  8. It is compiled against CPython's stable ABI (Py_LIMITED_API 3.11), so one binary runs
 *     in any host CPython >= 3.11; PythonFMU's used the full API of the build's version.
 *
 * The Python C-API symbols are left to the host, as in PythonFMU: a Python host provides
 * them; a C host loads libpython with RTLD_GLOBAL (or LD_PRELOAD) first.  Linking libpython
 * here would load a second interpreter into a host whose python is linked statically.
 *
 * The FMI 2.0 types below are the standard's ABI (FMI 2.0.4, sections 2.1.2 to 2.1.5),
 * declared here to keep the library one file.  Build: fmus/native_build.py.
 */
#define PY_SSIZE_T_CLEAN
/* the stable ABI of CPython 3.11: one binary serves every CPython >= 3.11 */
#define Py_LIMITED_API 0x030B0000
#include <Python.h>

#include <ctype.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define FMI2_EXPORT __attribute__((visibility("default")))

typedef void* fmi2Component;
typedef void* fmi2ComponentEnvironment;
typedef void* fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char* fmi2String;
typedef char fmi2Byte;
#define fmi2True 1
#define fmi2False 0

typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum {
    fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated
} fmi2StatusKind;

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String,
                                   fmi2String, ...);
typedef void* (*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void*);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);

typedef struct {
    const fmi2CallbackLogger logger;
    const fmi2CallbackAllocateMemory allocateMemory;
    const fmi2CallbackFreeMemory freeMemory;
    const fmi2StepFinished stepFinished;
    const fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

/* ------------------------------------------------------------------ the interpreter */

static pthread_once_t g_python_once = PTHREAD_ONCE_INIT;
static int g_python_ok = 0;
/* a thread that never had a Python thread state gets one kept for good (point 5) */
static __thread int t_thread_state_kept = 0;

static void start_python(void)
{
    if (!Py_IsInitialized()) {
        /* a C host: start the interpreter without its signal handlers (the host owns the
         * signals) and release the GIL; the thread state of this thread stays alive */
        Py_InitializeEx(0);
        PyEval_SaveThread();
    }
    g_python_ok = Py_IsInitialized();
}

/* Take the GIL for one FMI call (PyGILState_Ensure, with the kept state of point 5). */
static PyGILState_STATE gil_enter(void)
{
    if (!t_thread_state_kept) {
        if (PyGILState_GetThisThreadState() == NULL) {
            /* creates this thread's state and holds it (counter 1) ... */
            PyGILState_Ensure();
            /* ... and releases only the GIL: the state survives every later Release */
            PyEval_SaveThread();
        }
        t_thread_state_kept = 1;
    }
    return PyGILState_Ensure();
}

static void gil_leave(PyGILState_STATE s) { PyGILState_Release(s); }

/* ------------------------------------------------------------------ instances */

typedef struct {
    PyObject* cls;       /* the slave class (strong) */
    PyObject* slave;     /* the slave (strong) */
    PyObject* log_queue; /* slave._get_log_queue(), a list (strong) */
    PyObject* kwargs;    /* the constructor's keyword arguments, for fmi2Reset (strong) */
    PyObject* strings;   /* the bytes behind the last fmi2GetString values (strong or NULL) */
    PyObject* ser_state; /* the state whose serialization is cached (strong or NULL) */
    PyObject* ser_bytes; /* its serialization (strong or NULL) */
    char* name;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    int logging_on;
    char** categories; /* fmi2SetDebugLogging's filter (NULL: every category) */
    size_t n_categories;
    double last_successful_time;
} Instance;

/* method and attribute names, interned once (under the GIL) */
static PyObject *s_setup_experiment, *s_enter_init, *s_exit_init, *s_do_step, *s_terminate,
    *s_get_real, *s_get_integer, *s_get_boolean, *s_get_string, *s_set_real, *s_set_integer,
    *s_set_boolean, *s_set_string, *s_get_state, *s_set_state, *s_to_bytes, *s_from_bytes,
    *s_get_log_queue, *s_status, *s_category, *s_msg;

static int intern_names(void)
{
    if (s_msg != NULL) return 0;
#define INTERN(var, text) if ((var = PyUnicode_InternFromString(text)) == NULL) return -1
    INTERN(s_setup_experiment, "setup_experiment");
    INTERN(s_enter_init, "enter_initialization_mode");
    INTERN(s_exit_init, "exit_initialization_mode");
    INTERN(s_do_step, "do_step");
    INTERN(s_terminate, "terminate");
    INTERN(s_get_real, "get_real");
    INTERN(s_get_integer, "get_integer");
    INTERN(s_get_boolean, "get_boolean");
    INTERN(s_get_string, "get_string");
    INTERN(s_set_real, "set_real");
    INTERN(s_set_integer, "set_integer");
    INTERN(s_set_boolean, "set_boolean");
    INTERN(s_set_string, "set_string");
    INTERN(s_get_state, "_get_fmu_state");
    INTERN(s_set_state, "_set_fmu_state");
    INTERN(s_to_bytes, "_fmu_state_to_bytes");
    INTERN(s_from_bytes, "_fmu_state_from_bytes");
    INTERN(s_get_log_queue, "_get_log_queue");
    INTERN(s_status, "status");
    INTERN(s_category, "category");
    INTERN(s_msg, "msg");
#undef INTERN
    return 0;
}

/* ------------------------------------------------------------------ logging */

static const char* default_category(fmi2Status s)
{
    switch (s) {
        case fmi2Warning: return "logStatusWarning";
        case fmi2Discard: return "logStatusDiscard";
        case fmi2Error: return "logStatusError";
        case fmi2Fatal: return "logStatusFatal";
        default: return "logAll";
    }
}

static int category_enabled(const Instance* in, const char* category)
{
    if (in->categories == NULL) return 1;
    for (size_t i = 0; i < in->n_categories; i++)
        if (strcmp(in->categories[i], category) == 0) return 1;
    return 0;
}

/* Pass one message to the host's logger (point 4). */
static void emit(const Instance* in, const char* name, fmi2CallbackLogger logger,
                 fmi2ComponentEnvironment env, int logging_on, fmi2Status status,
                 const char* category, const char* text)
{
    if (logger == NULL) return;
    if (category == NULL || category[0] == '\0') category = default_category(status);
    if (status < fmi2Error && !(logging_on && (in == NULL || category_enabled(in, category))))
        return;
    size_t n = strlen(text), pct = 0;
    for (size_t i = 0; i < n; i++) pct += text[i] == '%';
    if (pct == 0) {
        logger(env, name ? name : "", status, category, text);
        return;
    }
    char* escaped = malloc(n + pct + 1);
    if (escaped == NULL) {
        logger(env, name ? name : "", status, category, "(out of memory for a log message)");
        return;
    }
    char* o = escaped;
    for (size_t i = 0; i < n; i++) {
        *o++ = text[i];
        if (text[i] == '%') *o++ = '%';
    }
    *o = '\0';
    logger(env, name ? name : "", status, category, escaped);
    free(escaped);
}

static void log_text(const Instance* in, fmi2Status status, const char* category, const char* fmt,
                     ...)
{
    char buf[2048];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    emit(in, in->name, in->logger, in->env, in->logging_on, status, category, buf);
}

/* UTF-8 text of a Python str (NULL if it is not one); the pointer lives as long as obj. */
static const char* utf8_of(PyObject* obj)
{
    if (obj == NULL || !PyUnicode_Check(obj)) return NULL;
    const char* s = PyUnicode_AsUTF8AndSize(obj, NULL);
    if (s == NULL) PyErr_Clear();
    return s;
}

/* Forward the messages the slave queued (LogMsg objects: status, category, msg) and empty
 * the queue.  Never leaves a Python error set. */
static void drain_log(Instance* in)
{
    PyObject* q = in->log_queue;
    if (q == NULL || !PyList_Check(q) || PyList_Size(q) == 0) return;
    PyObject* exc_type, *exc_value, *exc_tb;
    PyErr_Fetch(&exc_type, &exc_value, &exc_tb); /* a pending error survives the drain */
    Py_ssize_t n = PyList_Size(q);
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject* item = PyList_GetItem(q, i); /* borrowed */
        PyObject* st = PyObject_GetAttr(item, s_status);
        PyObject* cat = PyObject_GetAttr(item, s_category);
        PyObject* msg = PyObject_GetAttr(item, s_msg);
        long status = st ? PyLong_AsLong(st) : (long)fmi2OK;
        if (status < fmi2OK || status > fmi2Pending) status = fmi2OK;
        PyErr_Clear();
        const char* text = utf8_of(msg);
        PyObject* text_obj = NULL;
        if (text == NULL && msg != NULL) {
            text_obj = PyObject_Str(msg);
            text = utf8_of(text_obj);
        }
        PyErr_Clear();
        emit(in, in->name, in->logger, in->env, in->logging_on, (fmi2Status)status,
             utf8_of(cat), text ? text : "(a log message that is not text)");
        Py_XDECREF(text_obj);
        Py_XDECREF(st);
        Py_XDECREF(cat);
        Py_XDECREF(msg);
    }
    if (PyList_SetSlice(q, 0, n, NULL) != 0) PyErr_Clear();
    PyErr_Restore(exc_type, exc_value, exc_tb);
}

/* A Python exception left a call: log it, clear it, give back fmi2Error (point 3). */
static fmi2Status py_failure(Instance* in, const char* function)
{
    PyObject *type, *value, *tb;
    PyErr_Fetch(&type, &value, &tb);
    PyErr_NormalizeException(&type, &value, &tb);
    int interrupted = type != NULL && PyErr_GivenExceptionMatches(type, PyExc_KeyboardInterrupt);
    PyObject* repr = value != NULL ? PyObject_Repr(value) : NULL;
    const char* text = utf8_of(repr);
    PyErr_Clear();
    drain_log(in); /* what the slave logged before it failed comes first */
    log_text(in, fmi2Error, "logStatusError", "%s: %s", function,
             text ? text : "a Python exception that has no text");
    Py_XDECREF(repr);
    Py_XDECREF(type);
    Py_XDECREF(value);
    Py_XDECREF(tb);
    if (interrupted) PyErr_SetInterrupt();
    return fmi2Error;
}

/* The end of a call that returned `result` (a new reference or NULL). */
static fmi2Status finish(Instance* in, PyObject* result, const char* function)
{
    if (result == NULL) return py_failure(in, function);
    Py_DECREF(result);
    drain_log(in);
    return fmi2OK;
}

/* ------------------------------------------------------------------ helpers */

static char* copy_text(const char* s)
{
    if (s == NULL) return NULL;
    size_t n = strlen(s) + 1;
    char* out = malloc(n);
    if (out != NULL) memcpy(out, s, n);
    return out;
}

static void free_categories(Instance* in)
{
    for (size_t i = 0; i < in->n_categories; i++) free(in->categories[i]);
    free(in->categories);
    in->categories = NULL;
    in->n_categories = 0;
}

/* The local path of a file URI (RFC 8089: file:///p, file://localhost/p, file:/p), percent
 * decoded; a plain path is taken as it is.  malloc'ed, or NULL. */
static char* path_of_uri(const char* uri)
{
    const char* p = uri;
    if (strncmp(p, "file://localhost/", 17) == 0) p += 16;
    else if (strncmp(p, "file:///", 8) == 0) p += 7;
    else if (strncmp(p, "file:/", 6) == 0) p += 5;
    size_t n = strlen(p);
    char* out = malloc(n + 1);
    if (out == NULL) return NULL;
    char* o = out;
    for (size_t i = 0; i < n; i++) {
        if (p[i] == '%' && i + 2 < n && isxdigit((unsigned char)p[i + 1]) &&
            isxdigit((unsigned char)p[i + 2])) {
            char hex[3] = {p[i + 1], p[i + 2], 0};
            *o++ = (char)strtol(hex, NULL, 16);
            i += 2;
        } else {
            *o++ = p[i];
        }
    }
    *o = '\0';
    size_t len = strlen(out);
    while (len > 1 && out[len - 1] == '/') out[--len] = '\0';
    return out;
}

/* The first line of a small text file, without the line end; malloc'ed or NULL. */
static char* first_line(const char* folder, const char* file)
{
    char path[4096];
    snprintf(path, sizeof path, "%s/%s", folder, file);
    FILE* f = fopen(path, "r");
    if (f == NULL) return NULL;
    char line[1024];
    char* got = fgets(line, sizeof line, f);
    fclose(f);
    if (got == NULL) return NULL;
    line[strcspn(line, "\r\n")] = '\0';
    return copy_text(line);
}

/* The slave class of the module: the Fmi2Slave subclass defined in it with the longest MRO
 * (PythonFMU's rule).  New reference, or NULL with a Python error set. */
static PyObject* find_slave_class(PyObject* module, const char* module_name)
{
    PyObject* base_mod = PyImport_ImportModule("pythonfmu.fmi2slave");
    if (base_mod == NULL) return NULL;
    PyObject* base = PyObject_GetAttrString(base_mod, "Fmi2Slave");
    Py_DECREF(base_mod);
    if (base == NULL) return NULL;
    PyObject* dict = PyModule_GetDict(module); /* borrowed */
    PyObject *key, *value, *best = NULL;
    Py_ssize_t pos = 0, best_depth = -1;
    while (PyDict_Next(dict, &pos, &key, &value)) {
        if (!PyType_Check(value) || value == base) continue;
        int sub = PyObject_IsSubclass(value, base);
        if (sub < 0) { PyErr_Clear(); continue; }
        if (!sub) continue;
        PyObject* where = PyObject_GetAttrString(value, "__module__");
        const char* where_text = utf8_of(where);
        int here = where_text != NULL && strcmp(where_text, module_name) == 0;
        Py_XDECREF(where);
        PyErr_Clear();
        if (!here) continue;
        PyObject* mro = PyObject_GetAttrString(value, "__mro__");
        Py_ssize_t depth = mro != NULL && PyTuple_Check(mro) ? PyTuple_Size(mro) : 0;
        Py_XDECREF(mro);
        PyErr_Clear();
        if (depth > best_depth) { best = value; best_depth = depth; }
    }
    Py_DECREF(base);
    if (best == NULL) {
        PyErr_Format(PyExc_LookupError,
                     "module %s defines no subclass of pythonfmu.Fmi2Slave", module_name);
        return NULL;
    }
    Py_INCREF(best);
    return best;
}

/* Put `folder` first on sys.path unless it is on it already.  0, or -1 with an error set. */
static int ensure_on_sys_path(const char* folder)
{
    PyObject* path = PySys_GetObject("path"); /* borrowed */
    if (path == NULL || !PyList_Check(path)) {
        PyErr_SetString(PyExc_RuntimeError, "sys.path is not a list");
        return -1;
    }
    PyObject* entry = PyUnicode_FromString(folder);
    if (entry == NULL) return -1;
    int has = PySequence_Contains(path, entry);
    int rc = has < 0 ? -1 : has ? 0 : PyList_Insert(path, 0, entry);
    Py_DECREF(entry);
    return rc;
}

/* Construct the slave from in->cls and in->kwargs (replacing a previous one).  0 or -1. */
static int construct_slave(Instance* in)
{
    PyObject* args = PyTuple_New(0);
    if (args == NULL) return -1;
    PyObject* slave = PyObject_Call(in->cls, args, in->kwargs);
    Py_DECREF(args);
    if (slave == NULL) return -1;
    PyObject* queue = PyObject_CallMethodObjArgs(slave, s_get_log_queue, NULL);
    if (queue == NULL) { Py_DECREF(slave); return -1; }
    Py_XDECREF(in->slave);
    Py_XDECREF(in->log_queue);
    in->slave = slave;
    in->log_queue = queue;
    return 0;
}

static void drop_serialization_cache(Instance* in)
{
    Py_CLEAR(in->ser_state);
    Py_CLEAR(in->ser_bytes);
}

static void release_instance(Instance* in)
{
    Py_CLEAR(in->strings);
    drop_serialization_cache(in);
    Py_CLEAR(in->log_queue);
    Py_CLEAR(in->slave);
    Py_CLEAR(in->kwargs);
    Py_CLEAR(in->cls);
}

static void free_instance_memory(Instance* in)
{
    free_categories(in);
    free(in->name);
    free(in);
}

/* Guards of every call on an instance. */
#define BEGIN_CALL(function)                                                                   \
    Instance* in = (Instance*)c;                                                               \
    if (in == NULL) return fmi2Error;                                                          \
    (void)(function);                                                                          \
    PyGILState_STATE gil_ = gil_enter()
#define END_CALL(status_expr)                                                                  \
    do {                                                                                       \
        fmi2Status st_ = (status_expr);                                                        \
        gil_leave(gil_);                                                                       \
        return st_;                                                                            \
    } while (0)

/* ------------------------------------------------------------------ FMI: common */

FMI2_EXPORT const char* fmi2GetTypesPlatform(void) { return "default"; }
FMI2_EXPORT const char* fmi2GetVersion(void) { return "2.0"; }

FMI2_EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                                          fmi2String fmuGUID, fmi2String fmuResourceLocation,
                                          const fmi2CallbackFunctions* functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn)
{
    fmi2CallbackLogger logger = functions ? functions->logger : NULL;
    fmi2ComponentEnvironment env = functions ? functions->componentEnvironment : NULL;
    const char* name = instanceName ? instanceName : "";
#define REFUSE(...)                                                                            \
    do {                                                                                       \
        char msg_[2048];                                                                       \
        snprintf(msg_, sizeof msg_, __VA_ARGS__);                                              \
        emit(NULL, name, logger, env, 1, fmi2Error, "logStatusError", msg_);                   \
    } while (0)
    if (instanceName == NULL || instanceName[0] == '\0') {
        REFUSE("fmi2Instantiate: instanceName must be a non-empty string");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        REFUSE("fmi2Instantiate: fmuType %d: this FMU is for co-simulation only (fmi2CoSimulation"
               " = %d)", (int)fmuType, (int)fmi2CoSimulation);
        return NULL;
    }
    if (fmuResourceLocation == NULL) {
        REFUSE("fmi2Instantiate: fmuResourceLocation is NULL; the FMU needs its resources folder");
        return NULL;
    }
    char* resources = path_of_uri(fmuResourceLocation);
    if (resources == NULL) {
        REFUSE("fmi2Instantiate: out of memory");
        return NULL;
    }
    char* guid = first_line(resources, "fmu_guid.txt");
    if (guid != NULL && fmuGUID != NULL && strcmp(guid, fmuGUID) != 0) {
        REFUSE("fmi2Instantiate: fmuGUID %s does not match this FMU's guid %s (a model"
               " description of another build?)", fmuGUID, guid);
        free(guid);
        free(resources);
        return NULL;
    }
    free(guid);
    char* module_name = first_line(resources, "slavemodule.txt");
    if (module_name == NULL || module_name[0] == '\0') {
        REFUSE("fmi2Instantiate: %s/slavemodule.txt is missing or empty (is %s the FMU's"
               " resources folder?)", resources, fmuResourceLocation);
        free(module_name);
        free(resources);
        return NULL;
    }
    pthread_once(&g_python_once, start_python);
    if (!g_python_ok) {
        emit(NULL, name, logger, env, 1, fmi2Fatal, "logStatusFatal",
             "fmi2Instantiate: the Python interpreter could not be started");
        free(module_name);
        free(resources);
        return NULL;
    }
    Instance* in = calloc(1, sizeof *in);
    if (in == NULL || (in->name = copy_text(name)) == NULL) {
        REFUSE("fmi2Instantiate: out of memory");
        free(in);
        free(module_name);
        free(resources);
        return NULL;
    }
    in->logger = logger;
    in->env = env;
    in->logging_on = loggingOn != fmi2False;
    in->last_successful_time = 0.0;

    PyGILState_STATE gil = gil_enter();
    int ok = 0;
    const char* stage = "start";
    PyObject* module = NULL;
    if (Py_Version < Py_LIMITED_API) {
        REFUSE("fmi2Instantiate: this FMU's library uses the stable ABI of CPython 3.11 and needs"
               " CPython 3.11 or newer; the host runs %d.%d", (int)(Py_Version >> 24),
               (int)((Py_Version >> 16) & 0xff));
        goto done;
    }
    stage = "interning names";
    if (intern_names() != 0) goto done;
    stage = "sys.path";
    if (ensure_on_sys_path(resources) != 0) goto done;
    stage = "importing the slave module";
    module = PyImport_ImportModule(module_name);
    if (module == NULL) goto done;
    stage = "finding the slave class";
    in->cls = find_slave_class(module, module_name);
    if (in->cls == NULL) goto done;
    stage = "constructing the slave";
    in->kwargs = Py_BuildValue("{s:s,s:s,s:n,s:O}", "instance_name", name, "resources",
                               resources, "logger", (Py_ssize_t)0, "visible",
                               visible ? Py_True : Py_False);
    if (in->kwargs == NULL || construct_slave(in) != 0) goto done;
    drain_log(in);
    ok = 1;
done:
    if (!ok) {
        if (PyErr_Occurred()) {
            char function[160];
            snprintf(function, sizeof function, "fmi2Instantiate (%s, module %s from %s)", stage,
                     module_name, resources);
            py_failure(in, function);
        }
        release_instance(in);
    }
    Py_XDECREF(module);
    gil_leave(gil);
    free(module_name);
    free(resources);
    if (!ok) {
        free_instance_memory(in);
        return NULL;
    }
    return in;
#undef REFUSE
}

FMI2_EXPORT void fmi2FreeInstance(fmi2Component c)
{
    Instance* in = (Instance*)c;
    if (in == NULL) return;
    PyGILState_STATE gil = gil_enter();
    drain_log(in);
    release_instance(in);
    if (PyErr_Occurred()) PyErr_Clear();
    gil_leave(gil);
    free_instance_memory(in);
}

FMI2_EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn,
                                           size_t nCategories, const fmi2String categories[])
{
    Instance* in = (Instance*)c;
    if (in == NULL) return fmi2Error;
    free_categories(in);
    in->logging_on = loggingOn != fmi2False;
    if (nCategories > 0 && categories != NULL) {
        in->categories = calloc(nCategories, sizeof(char*));
        if (in->categories == NULL) return fmi2Error;
        for (size_t i = 0; i < nCategories; i++) {
            in->categories[i] = copy_text(categories[i] ? categories[i] : "");
            if (in->categories[i] == NULL) { free_categories(in); return fmi2Error; }
            in->n_categories = i + 1;
        }
    }
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                                           fmi2Real tolerance, fmi2Real startTime,
                                           fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    BEGIN_CALL("fmi2SetupExperiment");
    PyObject* start = PyFloat_FromDouble(startTime);
    PyObject* stop = stopTimeDefined ? PyFloat_FromDouble(stopTime) : Py_NewRef(Py_None);
    PyObject* tol = toleranceDefined ? PyFloat_FromDouble(tolerance) : Py_NewRef(Py_None);
    PyObject* r = NULL;
    if (start && stop && tol)
        r = PyObject_CallMethodObjArgs(in->slave, s_setup_experiment, start, stop, tol, NULL);
    Py_XDECREF(start);
    Py_XDECREF(stop);
    Py_XDECREF(tol);
    if (r != NULL) in->last_successful_time = startTime;
    END_CALL(finish(in, r, "fmi2SetupExperiment"));
}

FMI2_EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    BEGIN_CALL("fmi2EnterInitializationMode");
    END_CALL(finish(in, PyObject_CallMethodObjArgs(in->slave, s_enter_init, NULL),
                    "fmi2EnterInitializationMode"));
}

FMI2_EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    BEGIN_CALL("fmi2ExitInitializationMode");
    END_CALL(finish(in, PyObject_CallMethodObjArgs(in->slave, s_exit_init, NULL),
                    "fmi2ExitInitializationMode"));
}

FMI2_EXPORT fmi2Status fmi2Terminate(fmi2Component c)
{
    BEGIN_CALL("fmi2Terminate");
    END_CALL(finish(in, PyObject_CallMethodObjArgs(in->slave, s_terminate, NULL), "fmi2Terminate"));
}

FMI2_EXPORT fmi2Status fmi2Reset(fmi2Component c)
{
    BEGIN_CALL("fmi2Reset");
    Py_CLEAR(in->strings);
    drop_serialization_cache(in);
    drain_log(in);
    fmi2Status st = construct_slave(in) == 0 ? fmi2OK : py_failure(in, "fmi2Reset");
    if (st == fmi2OK) {
        in->last_successful_time = 0.0;
        drain_log(in);
    }
    END_CALL(st);
}

/* ------------------------------------------------------------------ FMI: values */

/* A list of the value references (new reference or NULL). */
static PyObject* vr_list(const fmi2ValueReference vr[], size_t nvr)
{
    PyObject* list = PyList_New((Py_ssize_t)nvr);
    if (list == NULL) return NULL;
    for (size_t i = 0; i < nvr; i++) {
        PyObject* v = PyLong_FromUnsignedLong(vr[i]);
        if (v == NULL) { Py_DECREF(list); return NULL; }
        PyList_SetItem(list, (Py_ssize_t)i, v); /* steals v */
    }
    return list;
}

/* Call slave.<getter>(vrs) and check that it gave a list of nvr values (new ref or NULL). */
static PyObject* get_values(Instance* in, PyObject* getter, const fmi2ValueReference vr[],
                            size_t nvr)
{
    if (nvr > 0 && vr == NULL) {
        PyErr_SetString(PyExc_ValueError, "vr is NULL with nvr > 0");
        return NULL;
    }
    PyObject* vrs = vr_list(vr, nvr);
    if (vrs == NULL) return NULL;
    PyObject* values = PyObject_CallMethodObjArgs(in->slave, getter, vrs, NULL);
    Py_DECREF(vrs);
    if (values == NULL) return NULL;
    if (!PyList_Check(values) || PyList_Size(values) != (Py_ssize_t)nvr) {
        PyErr_Format(PyExc_TypeError, "%U returned %R for %zu value references, not a list of"
                     " %zu values", getter, values, nvr, nvr);
        Py_DECREF(values);
        return NULL;
    }
    return values;
}

FMI2_EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                   fmi2Real value[])
{
    BEGIN_CALL("fmi2GetReal");
    PyObject* values = get_values(in, s_get_real, vr, nvr);
    if (values != NULL) {
        for (size_t i = 0; i < nvr; i++) {
            value[i] = PyFloat_AsDouble(PyList_GetItem(values, (Py_ssize_t)i));
            if (value[i] == -1.0 && PyErr_Occurred()) { Py_CLEAR(values); break; }
        }
    }
    END_CALL(finish(in, values, "fmi2GetReal"));
}

FMI2_EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[],
                                      size_t nvr, fmi2Integer value[])
{
    BEGIN_CALL("fmi2GetInteger");
    PyObject* values = get_values(in, s_get_integer, vr, nvr);
    if (values != NULL) {
        for (size_t i = 0; i < nvr; i++) {
            int overflow = 0;
            long v = PyLong_AsLongAndOverflow(PyList_GetItem(values, (Py_ssize_t)i), &overflow);
            if ((v == -1 && PyErr_Occurred()) || overflow || v < INT_MIN || v > INT_MAX) {
                if (!PyErr_Occurred())
                    PyErr_Format(PyExc_OverflowError, "Integer value reference %u does not fit"
                                 " fmi2Integer", vr[i]);
                Py_CLEAR(values);
                break;
            }
            value[i] = (fmi2Integer)v;
        }
    }
    END_CALL(finish(in, values, "fmi2GetInteger"));
}

FMI2_EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[],
                                      size_t nvr, fmi2Boolean value[])
{
    BEGIN_CALL("fmi2GetBoolean");
    PyObject* values = get_values(in, s_get_boolean, vr, nvr);
    if (values != NULL) {
        for (size_t i = 0; i < nvr; i++) {
            int t = PyObject_IsTrue(PyList_GetItem(values, (Py_ssize_t)i));
            if (t < 0) { Py_CLEAR(values); break; }
            value[i] = t ? fmi2True : fmi2False;
        }
    }
    END_CALL(finish(in, values, "fmi2GetBoolean"));
}

FMI2_EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[],
                                     size_t nvr, fmi2String value[])
{
    BEGIN_CALL("fmi2GetString");
    PyObject* values = get_values(in, s_get_string, vr, nvr);
    PyObject* kept = values ? PyList_New((Py_ssize_t)nvr) : NULL;
    if (values != NULL && kept == NULL) Py_CLEAR(values);
    if (values != NULL) {
        for (size_t i = 0; i < nvr; i++) {
            PyObject* b = PyUnicode_AsUTF8String(PyList_GetItem(values, (Py_ssize_t)i));
            if (b == NULL) { Py_CLEAR(values); break; }
            value[i] = PyBytes_AsString(b);
            PyList_SetItem(kept, (Py_ssize_t)i, b); /* steals b; kept holds it */
        }
    }
    if (values != NULL) { /* the strings stay valid until the next fmi2GetString */
        Py_XDECREF(in->strings);
        in->strings = kept;
    } else {
        Py_XDECREF(kept);
    }
    END_CALL(finish(in, values, "fmi2GetString"));
}

/* Call slave.<setter>(vrs, values) with values[i] = make(i) (new references). */
typedef PyObject* (*MakeValue)(const void* values, size_t i);
static PyObject* make_real(const void* v, size_t i) { return PyFloat_FromDouble(((const fmi2Real*)v)[i]); }
static PyObject* make_int(const void* v, size_t i) { return PyLong_FromLong(((const fmi2Integer*)v)[i]); }
static PyObject* make_bool(const void* v, size_t i) { return PyBool_FromLong(((const fmi2Boolean*)v)[i] != fmi2False); }
static PyObject* make_str(const void* v, size_t i)
{
    fmi2String s = ((const fmi2String*)v)[i];
    if (s == NULL) {
        PyErr_Format(PyExc_ValueError, "value[%zu] is NULL, not a string", i);
        return NULL;
    }
    return PyUnicode_FromString(s);
}

static PyObject* set_values(Instance* in, PyObject* setter, const fmi2ValueReference vr[],
                            size_t nvr, const void* values, MakeValue make)
{
    if (nvr > 0 && (vr == NULL || values == NULL)) {
        PyErr_SetString(PyExc_ValueError, "vr or value is NULL with nvr > 0");
        return NULL;
    }
    PyObject* vrs = vr_list(vr, nvr);
    PyObject* list = vrs ? PyList_New((Py_ssize_t)nvr) : NULL;
    if (list == NULL) { Py_XDECREF(vrs); return NULL; }
    for (size_t i = 0; i < nvr; i++) {
        PyObject* v = make(values, i);
        if (v == NULL) { Py_DECREF(vrs); Py_DECREF(list); return NULL; }
        PyList_SetItem(list, (Py_ssize_t)i, v); /* steals v */
    }
    PyObject* r = PyObject_CallMethodObjArgs(in->slave, setter, vrs, list, NULL);
    Py_DECREF(vrs);
    Py_DECREF(list);
    return r;
}

FMI2_EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                   const fmi2Real value[])
{
    BEGIN_CALL("fmi2SetReal");
    END_CALL(finish(in, set_values(in, s_set_real, vr, nvr, value, make_real), "fmi2SetReal"));
}

FMI2_EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[],
                                      size_t nvr, const fmi2Integer value[])
{
    BEGIN_CALL("fmi2SetInteger");
    END_CALL(finish(in, set_values(in, s_set_integer, vr, nvr, value, make_int),
                    "fmi2SetInteger"));
}

FMI2_EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[],
                                      size_t nvr, const fmi2Boolean value[])
{
    BEGIN_CALL("fmi2SetBoolean");
    END_CALL(finish(in, set_values(in, s_set_boolean, vr, nvr, value, make_bool),
                    "fmi2SetBoolean"));
}

FMI2_EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[],
                                     size_t nvr, const fmi2String value[])
{
    BEGIN_CALL("fmi2SetString");
    END_CALL(finish(in, set_values(in, s_set_string, vr, nvr, value, make_str),
                    "fmi2SetString"));
}

/* ------------------------------------------------------------------ FMI: FMU state */

FMI2_EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* FMUstate)
{
    BEGIN_CALL("fmi2GetFMUstate");
    if (FMUstate == NULL) {
        log_text(in, fmi2Error, "logStatusError", "fmi2GetFMUstate: FMUstate is NULL");
        END_CALL(fmi2Error);
    }
    PyObject* state = PyObject_CallMethodObjArgs(in->slave, s_get_state, NULL);
    if (state == NULL) END_CALL(py_failure(in, "fmi2GetFMUstate"));
    PyObject* old = (PyObject*)*FMUstate; /* a state to overwrite (FMI 2.0, 2.1.8) */
    *FMUstate = state;
    if (old == in->ser_state) drop_serialization_cache(in);
    Py_XDECREF(old);
    drain_log(in);
    END_CALL(fmi2OK);
}

FMI2_EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    BEGIN_CALL("fmi2SetFMUstate");
    if (FMUstate == NULL) {
        log_text(in, fmi2Error, "logStatusError", "fmi2SetFMUstate: FMUstate is NULL");
        END_CALL(fmi2Error);
    }
    END_CALL(finish(in, PyObject_CallMethodObjArgs(in->slave, s_set_state, (PyObject*)FMUstate, NULL),
                    "fmi2SetFMUstate"));
}

FMI2_EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* FMUstate)
{
    BEGIN_CALL("fmi2FreeFMUstate");
    if (FMUstate != NULL && *FMUstate != NULL) {
        PyObject* state = (PyObject*)*FMUstate;
        if (state == in->ser_state) drop_serialization_cache(in);
        Py_DECREF(state);
        *FMUstate = NULL;
    }
    END_CALL(fmi2OK);
}

/* The serialization of `state` (borrowed; cached for the size-then-serialize pair). */
static PyObject* serialized(Instance* in, PyObject* state)
{
    if (state != in->ser_state) {
        PyObject* bytes = PyObject_CallMethodObjArgs(in->cls, s_to_bytes, state, NULL);
        if (bytes == NULL) return NULL;
        if (!PyBytes_Check(bytes)) {
            PyErr_Format(PyExc_TypeError, "_fmu_state_to_bytes returned %R, not bytes", bytes);
            Py_DECREF(bytes);
            return NULL;
        }
        drop_serialization_cache(in);
        Py_INCREF(state);
        in->ser_state = state;
        in->ser_bytes = bytes;
    }
    return in->ser_bytes;
}

FMI2_EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate,
                                                  size_t* size)
{
    BEGIN_CALL("fmi2SerializedFMUstateSize");
    if (FMUstate == NULL || size == NULL) {
        log_text(in, fmi2Error, "logStatusError", "fmi2SerializedFMUstateSize: NULL argument");
        END_CALL(fmi2Error);
    }
    PyObject* bytes = serialized(in, (PyObject*)FMUstate);
    if (bytes == NULL) END_CALL(py_failure(in, "fmi2SerializedFMUstateSize"));
    *size = (size_t)PyBytes_Size(bytes);
    END_CALL(fmi2OK);
}

FMI2_EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                             fmi2Byte serializedState[], size_t size)
{
    BEGIN_CALL("fmi2SerializeFMUstate");
    if (FMUstate == NULL || (serializedState == NULL && size > 0)) {
        log_text(in, fmi2Error, "logStatusError", "fmi2SerializeFMUstate: NULL argument");
        END_CALL(fmi2Error);
    }
    PyObject* bytes = serialized(in, (PyObject*)FMUstate);
    if (bytes == NULL) END_CALL(py_failure(in, "fmi2SerializeFMUstate"));
    size_t n = (size_t)PyBytes_Size(bytes);
    if (size < n) {
        log_text(in, fmi2Error, "logStatusError", "fmi2SerializeFMUstate: size %zu is less than"
                 " the %zu bytes fmi2SerializedFMUstateSize gave", size, n);
        END_CALL(fmi2Error);
    }
    memcpy(serializedState, PyBytes_AsString(bytes), n);
    END_CALL(fmi2OK);
}

FMI2_EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c,
                                               const fmi2Byte serializedState[], size_t size,
                                               fmi2FMUstate* FMUstate)
{
    BEGIN_CALL("fmi2DeSerializeFMUstate");
    if (FMUstate == NULL || (serializedState == NULL && size > 0)) {
        log_text(in, fmi2Error, "logStatusError", "fmi2DeSerializeFMUstate: NULL argument");
        END_CALL(fmi2Error);
    }
    PyObject* bytes = PyBytes_FromStringAndSize(serializedState, (Py_ssize_t)size);
    PyObject* state = bytes ? PyObject_CallMethodObjArgs(in->cls, s_from_bytes, bytes, NULL) : NULL;
    Py_XDECREF(bytes);
    if (state == NULL) END_CALL(py_failure(in, "fmi2DeSerializeFMUstate"));
    PyObject* old = (PyObject*)*FMUstate;
    *FMUstate = state;
    if (old != NULL && old == in->ser_state) drop_serialization_cache(in);
    Py_XDECREF(old);
    drain_log(in);
    END_CALL(fmi2OK);
}

FMI2_EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c,
                                                    const fmi2ValueReference vUnknown_ref[],
                                                    size_t nUnknown,
                                                    const fmi2ValueReference vKnown_ref[],
                                                    size_t nKnown, const fmi2Real dvKnown[],
                                                    fmi2Real dvUnknown[])
{
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown;
    (void)dvUnknown;
    BEGIN_CALL("fmi2GetDirectionalDerivative");
    log_text(in, fmi2Error, "logStatusError", "fmi2GetDirectionalDerivative: not provided"
             " (providesDirectionalDerivative is false)");
    END_CALL(fmi2Error);
}

/* ------------------------------------------------------------------ FMI: co-simulation */

FMI2_EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c,
                                                   const fmi2ValueReference vr[], size_t nvr,
                                                   const fmi2Integer order[],
                                                   const fmi2Real value[])
{
    (void)vr; (void)order; (void)value;
    BEGIN_CALL("fmi2SetRealInputDerivatives");
    log_text(in, fmi2Error, "logStatusError", "fmi2SetRealInputDerivatives: %zu input(s): this"
             " FMU cannot interpolate inputs (canInterpolateInputs is false)", nvr);
    END_CALL(fmi2Error);
}

FMI2_EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c,
                                                    const fmi2ValueReference vr[], size_t nvr,
                                                    const fmi2Integer order[],
                                                    fmi2Real value[])
{
    (void)vr; (void)order; (void)value;
    BEGIN_CALL("fmi2GetRealOutputDerivatives");
    log_text(in, fmi2Error, "logStatusError", "fmi2GetRealOutputDerivatives: %zu output(s):"
             " this FMU gives no output derivatives (maxOutputDerivativeOrder is 0)", nvr);
    END_CALL(fmi2Error);
}

FMI2_EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                                  fmi2Real communicationStepSize,
                                  fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    BEGIN_CALL("fmi2DoStep");
    PyObject* t = PyFloat_FromDouble(currentCommunicationPoint);
    PyObject* h = PyFloat_FromDouble(communicationStepSize);
    PyObject* r = NULL;
    if (t != NULL && h != NULL) r = PyObject_CallMethodObjArgs(in->slave, s_do_step, t, h, NULL);
    Py_XDECREF(t);
    Py_XDECREF(h);
    if (r == NULL) END_CALL(py_failure(in, "fmi2DoStep"));
    int accepted = PyObject_IsTrue(r);
    Py_DECREF(r);
    if (accepted < 0) END_CALL(py_failure(in, "fmi2DoStep"));
    if (accepted) in->last_successful_time = currentCommunicationPoint + communicationStepSize;
    drain_log(in);
    END_CALL(accepted ? fmi2OK : fmi2Discard);
}

FMI2_EXPORT fmi2Status fmi2CancelStep(fmi2Component c)
{
    BEGIN_CALL("fmi2CancelStep");
    log_text(in, fmi2Error, "logStatusError", "fmi2CancelStep: this FMU steps synchronously;"
             " there is no step to cancel");
    END_CALL(fmi2Error);
}

FMI2_EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status* value)
{
    (void)value;
    BEGIN_CALL("fmi2GetStatus");
    log_text(in, fmi2Discard, "logStatusDiscard", "fmi2GetStatus(%d): not available (the FMU"
             " steps synchronously)", (int)s);
    END_CALL(fmi2Discard);
}

FMI2_EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s,
                                         fmi2Real* value)
{
    Instance* in = (Instance*)c;
    if (in == NULL || value == NULL) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) {
        *value = in->last_successful_time;
        return fmi2OK;
    }
    return fmi2Discard;
}

FMI2_EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s,
                                            fmi2Integer* value)
{
    (void)s; (void)value;
    return c == NULL ? fmi2Error : fmi2Discard;
}

FMI2_EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s,
                                            fmi2Boolean* value)
{
    if (c == NULL || value == NULL) return fmi2Error;
    if (s == fmi2Terminated) {
        *value = fmi2False; /* the slave never asks to end the simulation */
        return fmi2OK;
    }
    return fmi2Discard;
}

FMI2_EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s,
                                           fmi2String* value)
{
    (void)s; (void)value;
    return c == NULL ? fmi2Error : fmi2Discard;
}
