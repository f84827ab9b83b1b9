//! The part of [`export_fmi3!`](crate::export_fmi3!) that exports the getters and setters.

/// Part of [`export_fmi3!`](crate::export_fmi3!): fmi3Get* and fmi3Set* of every type, those the
/// models have no variable of included (they refuse any value reference). It expands inside
/// `export_fmi3!`'s module and uses its names.
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi3_export_variables {
    () => {
        /// Getters and setters of a type the model has no variable of.
        macro_rules! absent_type {
            ($get:ident, $set:ident, $t:ty, $label:literal) => {
                #[no_mangle]
                pub unsafe extern "C" fn $get(
                    c: fmi3Instance,
                    vrs: *const fmi3ValueReference,
                    nvr: usize,
                    _values: *mut $t,
                    _nValues: usize,
                ) -> fmi3Status {
                    unsafe {
                        k::no_such_type::<M>(c, stringify!($get), Call::Get, vrs, nvr, $label)
                    }
                }
                #[no_mangle]
                pub unsafe extern "C" fn $set(
                    c: fmi3Instance,
                    vrs: *const fmi3ValueReference,
                    nvr: usize,
                    _values: *const $t,
                    _nValues: usize,
                ) -> fmi3Status {
                    unsafe {
                        k::no_such_type::<M>(c, stringify!($set), Call::Set, vrs, nvr, $label)
                    }
                }
            };
        }

        #[no_mangle]
        pub unsafe extern "C" fn fmi3GetFloat64(
            c: fmi3Instance,
            vrs: *const fmi3ValueReference,
            nvr: usize,
            values: *mut fmi3Float64,
            nValues: usize,
        ) -> fmi3Status {
            unsafe {
                k::get::<M, _>(
                    c,
                    "fmi3GetFloat64",
                    vrs,
                    nvr,
                    values,
                    nValues,
                    Type::Float64,
                    k::float64,
                )
            }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi3GetInt32(
            c: fmi3Instance,
            vrs: *const fmi3ValueReference,
            nvr: usize,
            values: *mut fmi3Int32,
            nValues: usize,
        ) -> fmi3Status {
            unsafe {
                k::get::<M, _>(
                    c,
                    "fmi3GetInt32",
                    vrs,
                    nvr,
                    values,
                    nValues,
                    Type::Int32,
                    k::int32,
                )
            }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi3GetUInt64(
            c: fmi3Instance,
            vrs: *const fmi3ValueReference,
            nvr: usize,
            values: *mut fmi3UInt64,
            nValues: usize,
        ) -> fmi3Status {
            unsafe {
                k::get::<M, _>(
                    c,
                    "fmi3GetUInt64",
                    vrs,
                    nvr,
                    values,
                    nValues,
                    Type::UInt64,
                    k::uint64,
                )
            }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi3GetInt64(
            c: fmi3Instance,
            vrs: *const fmi3ValueReference,
            nvr: usize,
            values: *mut fmi3Int64,
            nValues: usize,
        ) -> fmi3Status {
            unsafe {
                k::get::<M, _>(
                    c,
                    "fmi3GetInt64",
                    vrs,
                    nvr,
                    values,
                    nValues,
                    Type::Enumeration,
                    k::enumeration,
                )
            }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi3GetBoolean(
            c: fmi3Instance,
            vrs: *const fmi3ValueReference,
            nvr: usize,
            values: *mut fmi3Boolean,
            nValues: usize,
        ) -> fmi3Status {
            unsafe {
                k::get::<M, _>(
                    c,
                    "fmi3GetBoolean",
                    vrs,
                    nvr,
                    values,
                    nValues,
                    Type::Boolean,
                    k::boolean,
                )
            }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi3SetFloat64(
            c: fmi3Instance,
            vrs: *const fmi3ValueReference,
            nvr: usize,
            values: *const fmi3Float64,
            nValues: usize,
        ) -> fmi3Status {
            unsafe {
                k::set::<M, _>(
                    c,
                    "fmi3SetFloat64",
                    vrs,
                    nvr,
                    values,
                    nValues,
                    Value::Float64,
                )
            }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi3SetInt32(
            c: fmi3Instance,
            vrs: *const fmi3ValueReference,
            nvr: usize,
            values: *const fmi3Int32,
            nValues: usize,
        ) -> fmi3Status {
            unsafe { k::set::<M, _>(c, "fmi3SetInt32", vrs, nvr, values, nValues, Value::Int32) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi3SetUInt64(
            c: fmi3Instance,
            vrs: *const fmi3ValueReference,
            nvr: usize,
            values: *const fmi3UInt64,
            nValues: usize,
        ) -> fmi3Status {
            unsafe { k::set::<M, _>(c, "fmi3SetUInt64", vrs, nvr, values, nValues, Value::UInt64) }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi3SetInt64(
            c: fmi3Instance,
            vrs: *const fmi3ValueReference,
            nvr: usize,
            values: *const fmi3Int64,
            nValues: usize,
        ) -> fmi3Status {
            unsafe {
                k::set::<M, _>(
                    c,
                    "fmi3SetInt64",
                    vrs,
                    nvr,
                    values,
                    nValues,
                    Value::Enumeration,
                )
            }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi3SetBoolean(
            c: fmi3Instance,
            vrs: *const fmi3ValueReference,
            nvr: usize,
            values: *const fmi3Boolean,
            nValues: usize,
        ) -> fmi3Status {
            unsafe {
                k::set::<M, _>(
                    c,
                    "fmi3SetBoolean",
                    vrs,
                    nvr,
                    values,
                    nValues,
                    Value::Boolean,
                )
            }
        }
        absent_type!(fmi3GetFloat32, fmi3SetFloat32, fmi3Float32, "Float32");
        absent_type!(fmi3GetInt8, fmi3SetInt8, fmi3Int8, "Int8");
        absent_type!(fmi3GetUInt8, fmi3SetUInt8, fmi3UInt8, "UInt8");
        absent_type!(fmi3GetInt16, fmi3SetInt16, fmi3Int16, "Int16");
        absent_type!(fmi3GetUInt16, fmi3SetUInt16, fmi3UInt16, "UInt16");
        absent_type!(fmi3GetUInt32, fmi3SetUInt32, fmi3UInt32, "UInt32");
        absent_type!(fmi3GetString, fmi3SetString, fmi3String, "String");

        #[no_mangle]
        pub unsafe extern "C" fn fmi3GetBinary(
            c: fmi3Instance,
            vrs: *const fmi3ValueReference,
            nvr: usize,
            _valueSizes: *mut usize,
            _values: *mut fmi3Binary,
            _nValues: usize,
        ) -> fmi3Status {
            unsafe { k::no_such_type::<M>(c, "fmi3GetBinary", Call::Get, vrs, nvr, "Binary") }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi3SetBinary(
            c: fmi3Instance,
            vrs: *const fmi3ValueReference,
            nvr: usize,
            _valueSizes: *const usize,
            _values: *const fmi3Binary,
            _nValues: usize,
        ) -> fmi3Status {
            unsafe { k::no_such_type::<M>(c, "fmi3SetBinary", Call::Set, vrs, nvr, "Binary") }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi3GetClock(
            c: fmi3Instance,
            vrs: *const fmi3ValueReference,
            nvr: usize,
            _values: *mut fmi3Clock,
        ) -> fmi3Status {
            unsafe { k::no_such_type::<M>(c, "fmi3GetClock", Call::Get, vrs, nvr, "Clock") }
        }
        #[no_mangle]
        pub unsafe extern "C" fn fmi3SetClock(
            c: fmi3Instance,
            vrs: *const fmi3ValueReference,
            nvr: usize,
            _values: *const fmi3Clock,
        ) -> fmi3Status {
            unsafe { k::no_such_type::<M>(c, "fmi3SetClock", Call::Set, vrs, nvr, "Clock") }
        }
    };
}
