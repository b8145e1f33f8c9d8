<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="CFmi3Types" instantiationToken="{6a1f3e2c-3b51-4f9a-9e0d-f3f3f3f30001}"
  description="FMI 3 test FMU in C: one input and one output of every numeric type, Boolean and String" generationTool="hand-written">
  <CoSimulation modelIdentifier="c_fmi3_types" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="true" canSerializeFMUState="true"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="Events: the end of the simulation"/>
    <Category name="logStatusError" description="Errors, with their reason"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.1"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s" description="Simulation time"/>
    <Float32 name="u_f32" valueReference="1" causality="input" start="0.5" description="Float32 input"/>
    <Float32 name="y_f32" valueReference="2" causality="output" description="u_f32 plus the step count, in Float32"/>
    <Float64 name="u_f64" valueReference="3" causality="input" start="1.5" description="Float64 input"/>
    <Float64 name="y_f64" valueReference="4" causality="output" description="u_f64 plus the step count, in Float64"/>
    <Int8 name="u_i8" valueReference="5" causality="input" start="120" description="Int8 input"/>
    <Int8 name="y_i8" valueReference="6" causality="output" description="u_i8 plus the step count, in Int8"/>
    <UInt8 name="u_u8" valueReference="7" causality="input" start="250" description="UInt8 input"/>
    <UInt8 name="y_u8" valueReference="8" causality="output" description="u_u8 plus the step count, in UInt8"/>
    <Int16 name="u_i16" valueReference="9" causality="input" start="-32760" description="Int16 input"/>
    <Int16 name="y_i16" valueReference="10" causality="output" description="u_i16 plus the step count, in Int16"/>
    <UInt16 name="u_u16" valueReference="11" causality="input" start="65530" description="UInt16 input"/>
    <UInt16 name="y_u16" valueReference="12" causality="output" description="u_u16 plus the step count, in UInt16"/>
    <Int32 name="u_i32" valueReference="13" causality="input" start="2147483640" description="Int32 input"/>
    <Int32 name="y_i32" valueReference="14" causality="output" description="u_i32 plus the step count, in Int32"/>
    <UInt32 name="u_u32" valueReference="15" causality="input" start="4294967290" description="UInt32 input"/>
    <UInt32 name="y_u32" valueReference="16" causality="output" description="u_u32 plus the step count, in UInt32"/>
    <Int64 name="u_i64" valueReference="17" causality="input" start="-5000000000" description="Int64 input"/>
    <Int64 name="y_i64" valueReference="18" causality="output" description="u_i64 plus the step count, in Int64"/>
    <UInt64 name="u_u64" valueReference="19" causality="input" start="5000000000" description="UInt64 input"/>
    <UInt64 name="y_u64" valueReference="20" causality="output" description="u_u64 plus the step count, in UInt64"/>
    <Boolean name="u_b" valueReference="21" causality="input" start="false" description="Boolean input"/>
    <Boolean name="y_b" valueReference="22" causality="output" description="u_b plus the step count, in Boolean"/>
    <String name="u_s" valueReference="23" causality="input" description="String input"><Start value="a"/></String>
    <String name="y_s" valueReference="24" causality="output" description="u_s plus the step count, in String"/>
    <UInt32 name="stop_after" valueReference="25" causality="parameter" variability="fixed" start="0" description="The doStep that makes the step count equal to it terminates the simulation (0: never)"/>
    <Boolean name="early_return" valueReference="26" causality="parameter" variability="fixed" start="false" description="Every doStep claims an early return"/>
    <Binary name="u_bin" valueReference="27" causality="input" description="Binary input"><Start value="01ff"/></Binary>
    <Binary name="y_bin" valueReference="28" causality="output" description="each byte of u_bin plus the step count"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2" dependencies="1"/>
    <Output valueReference="4" dependencies="3"/>
    <Output valueReference="6" dependencies="5"/>
    <Output valueReference="8" dependencies="7"/>
    <Output valueReference="10" dependencies="9"/>
    <Output valueReference="12" dependencies="11"/>
    <Output valueReference="14" dependencies="13"/>
    <Output valueReference="16" dependencies="15"/>
    <Output valueReference="18" dependencies="17"/>
    <Output valueReference="20" dependencies="19"/>
    <Output valueReference="22" dependencies="21"/>
    <Output valueReference="24" dependencies="23"/>
    <Output valueReference="28" dependencies="27"/>
    <InitialUnknown valueReference="28" dependencies="27"/>
    <InitialUnknown valueReference="2" dependencies="1"/>
    <InitialUnknown valueReference="4" dependencies="3"/>
    <InitialUnknown valueReference="6" dependencies="5"/>
    <InitialUnknown valueReference="8" dependencies="7"/>
    <InitialUnknown valueReference="10" dependencies="9"/>
    <InitialUnknown valueReference="12" dependencies="11"/>
    <InitialUnknown valueReference="14" dependencies="13"/>
    <InitialUnknown valueReference="16" dependencies="15"/>
    <InitialUnknown valueReference="18" dependencies="17"/>
    <InitialUnknown valueReference="20" dependencies="19"/>
    <InitialUnknown valueReference="22" dependencies="21"/>
    <InitialUnknown valueReference="24" dependencies="23"/>
  </ModelStructure>
</fmiModelDescription>
