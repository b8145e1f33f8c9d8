<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="CFmi3Arrays" instantiationToken="{6a1f3e2c-3b51-4f9a-9e0d-f3f3f3f30002}"
  description="FMI 3 test FMU in C: fixed, two-dimensional and structural-parameter array variables" generationTool="hand-written">
  <CoSimulation modelIdentifier="c_fmi3_arrays" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="true" canSerializeFMUState="true"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="Events"/>
    <Category name="logStatusError" description="Errors, with their reason"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.1"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s" description="Simulation time"/>
    <UInt64 name="n" valueReference="1" causality="structuralParameter" variability="fixed" start="3" min="1" max="8" description="Number of elements of x"/>
    <Float64 name="u" valueReference="2" causality="input" start="1 2 3" description="Input vector"><Dimension start="3"/></Float64>
    <Float64 name="y" valueReference="3" causality="output" description="2 u"><Dimension start="3"/></Float64>
    <Float64 name="A" valueReference="4" causality="parameter" variability="fixed" start="1 0 0 0 1 0.5" description="Matrix, row-major"><Dimension start="2"/><Dimension start="3"/></Float64>
    <Float64 name="z" valueReference="5" causality="output" description="A u"><Dimension start="2"/></Float64>
    <Float64 name="x" valueReference="6" causality="output" unit="s" description="x[i] grows by h (sum(u) + i) per step"><Dimension valueReference="1"/></Float64>
    <Float64 name="total" valueReference="7" causality="output" unit="s" description="sum(x)"/>
    <Int64 name="offset" valueReference="8" causality="parameter" variability="fixed" start="0" description="Added to ticks"/>
    <Int64 name="ticks" valueReference="9" causality="output" variability="discrete" description="offset plus the number of doSteps"/>
    <UInt32 name="stop_after" valueReference="10" causality="parameter" variability="fixed" start="0" description="The doStep that makes the number of doSteps equal to it terminates the simulation (0: never)"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="3" dependencies="2"/>
    <Output valueReference="5" dependencies="2"/>
    <Output valueReference="6" dependencies=""/>
    <Output valueReference="7" dependencies=""/>
    <Output valueReference="9" dependencies=""/>
    <InitialUnknown valueReference="3" dependencies="2"/>
    <InitialUnknown valueReference="5" dependencies="2"/>
    <InitialUnknown valueReference="6" dependencies=""/>
    <InitialUnknown valueReference="7" dependencies=""/>
    <InitialUnknown valueReference="9" dependencies=""/>
  </ModelStructure>
</fmiModelDescription>
