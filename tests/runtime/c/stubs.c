/* The FMI functions the test models do not implement: present (importers look them up), failing if called.
 * Compiled without the FMI headers, so one argument-less definition serves every signature. */
#define STUB(name) int name(void) { return 3; /* fmi2Error / fmi3Error */ }
#if FMI_MAJOR == 2
STUB(fmi2GetString) STUB(fmi2SetString) STUB(fmi2GetFMUstate) STUB(fmi2SetFMUstate) STUB(fmi2FreeFMUstate)
STUB(fmi2SerializedFMUstateSize) STUB(fmi2SerializeFMUstate) STUB(fmi2DeSerializeFMUstate)
STUB(fmi2GetDirectionalDerivative) STUB(fmi2SetRealInputDerivatives) STUB(fmi2GetRealOutputDerivatives)
STUB(fmi2CancelStep) STUB(fmi2GetRealStatus) STUB(fmi2GetIntegerStatus) STUB(fmi2GetStringStatus)
#else
STUB(fmi3InstantiateModelExchange) STUB(fmi3InstantiateScheduledExecution) STUB(fmi3EnterEventMode)
STUB(fmi3GetFloat32) STUB(fmi3GetInt8) STUB(fmi3GetUInt8) STUB(fmi3GetInt16) STUB(fmi3GetUInt16)
STUB(fmi3GetInt32) STUB(fmi3GetUInt32) STUB(fmi3GetInt64) STUB(fmi3GetUInt64) STUB(fmi3GetBoolean)
STUB(fmi3GetString) STUB(fmi3GetBinary) STUB(fmi3GetClock) STUB(fmi3SetFloat32) STUB(fmi3SetInt8)
STUB(fmi3SetUInt8) STUB(fmi3SetInt16) STUB(fmi3SetUInt16) STUB(fmi3SetInt32) STUB(fmi3SetUInt32)
STUB(fmi3SetInt64) STUB(fmi3SetUInt64) STUB(fmi3SetBoolean) STUB(fmi3SetString) STUB(fmi3SetBinary)
STUB(fmi3SetClock) STUB(fmi3GetNumberOfVariableDependencies) STUB(fmi3GetVariableDependencies)
STUB(fmi3GetFMUState) STUB(fmi3SetFMUState) STUB(fmi3FreeFMUState) STUB(fmi3SerializedFMUStateSize)
STUB(fmi3SerializeFMUState) STUB(fmi3DeserializeFMUState) STUB(fmi3GetDirectionalDerivative)
STUB(fmi3GetAdjointDerivative) STUB(fmi3EnterConfigurationMode) STUB(fmi3ExitConfigurationMode)
STUB(fmi3GetIntervalDecimal) STUB(fmi3GetIntervalFraction) STUB(fmi3GetShiftDecimal) STUB(fmi3GetShiftFraction)
STUB(fmi3SetIntervalDecimal) STUB(fmi3SetIntervalFraction) STUB(fmi3SetShiftDecimal) STUB(fmi3SetShiftFraction)
STUB(fmi3EvaluateDiscreteStates) STUB(fmi3UpdateDiscreteStates) STUB(fmi3EnterContinuousTimeMode)
STUB(fmi3CompletedIntegratorStep) STUB(fmi3SetTime) STUB(fmi3SetContinuousStates)
STUB(fmi3GetContinuousStateDerivatives) STUB(fmi3GetEventIndicators) STUB(fmi3GetContinuousStates)
STUB(fmi3GetNominalsOfContinuousStates) STUB(fmi3GetNumberOfEventIndicators) STUB(fmi3GetNumberOfContinuousStates)
STUB(fmi3GetOutputDerivatives) STUB(fmi3ActivateModelPartition)
#endif
